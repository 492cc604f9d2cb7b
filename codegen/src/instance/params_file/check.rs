//! Whether params fit their problem: every size, and finite numbers everywhere.

use super::{FieldError, count};
use crate::instance::params::Params;
use crate::spec::problem::{ModelMatrix, Problem};

/// Whether `params` fits `problem`: sizes, and finite numbers everywhere.
pub fn check_params(problem: &Problem, params: &Params) -> Result<(), FieldError> {
    let (nx, t) = (problem.nx(), problem.horizon);
    fn finite<'a>(field: &str, mut v: impl Iterator<Item = &'a f64>) -> Result<(), FieldError> {
        if v.all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(FieldError::new(field, "expected finite numbers"))
        }
    }
    for (name, v) in [
        ("x0", &params.x0),
        ("w", &params.w),
        ("target", &params.target),
    ] {
        if v.len() != nx {
            return Err(FieldError::new(
                name,
                format!("expected {}, found {}", count(nx, "number"), v.len()),
            ));
        }
        finite(name, v.iter())?;
    }
    if params.bounds.len() != problem.bound_slots.len() {
        return Err(FieldError::new(
            "bounds",
            format!(
                "expected {} (one per run-time bound), found {}",
                count(problem.bound_slots.len(), "value"),
                params.bounds.len()
            ),
        ));
    }
    finite("bounds", params.bounds.iter())?;
    if params.polytopes.len() != problem.polytopes.len() {
        return Err(FieldError::new(
            "polytopes",
            format!(
                "expected {} (one per polytope group of the spec), found {}",
                count(problem.polytopes.len(), "group"),
                params.polytopes.len()
            ),
        ));
    }
    for (g, (stages, group)) in params.polytopes.iter().zip(&problem.polytopes).enumerate() {
        if stages.len() != t {
            return Err(FieldError::new(
                format!("polytopes[{g}].stages"),
                format!("expected {t} stages (k = 1..={t}), found {}", stages.len()),
            ));
        }
        for (k, s) in stages.iter().enumerate() {
            let field = format!("polytopes[{g}].stages[{k}]");
            if s.a.shape() != (group.rows, group.states.len()) || s.b.len() != group.rows {
                return Err(FieldError::new(
                    field,
                    format!(
                        "expected a {}x{} `a` and {} offsets",
                        group.rows,
                        group.states.len(),
                        group.rows
                    ),
                ));
            }
            finite(&field, s.a.iter().chain(s.b.iter()))?;
        }
    }
    let rt = &problem.runtime;
    for (key, list, m) in [
        ("a", &params.a, ModelMatrix::A),
        ("b", &params.b, ModelMatrix::B),
    ] {
        let stages = if rt.has(m) { rt.model_stages(t) } else { 0 };
        let cols = if m == ModelMatrix::A {
            rt.axis_nx
        } else {
            rt.axis_nu
        };
        if list.len() != stages || list.iter().any(|x| x.shape() != (rt.axis_nx, cols)) {
            return Err(FieldError::new(
                key,
                format!("expected {stages} matrices of {}x{cols}", rt.axis_nx),
            ));
        }
        finite(key, list.iter().flat_map(|x| x.iter()))?;
    }
    for (key, v, on, n) in [
        ("q", &params.q, rt.q, problem.axis_states()),
        ("r", &params.r, rt.r, problem.axis_inputs()),
        ("qf", &params.qf, rt.qf, problem.axis_states()),
    ] {
        let n = if on { n } else { 0 };
        if v.len() != n {
            return Err(FieldError::new(
                key,
                format!("expected {}, found {}", count(n, "number"), v.len()),
            ));
        }
        finite(key, v.iter())?;
    }
    let stages = if rt.per_stage_reference { t } else { 0 };
    if params.targets.len() != stages || params.targets.iter().any(|x| x.len() != nx) {
        return Err(FieldError::new(
            "target.stages",
            format!("expected {stages} states of {nx} numbers"),
        ));
    }
    finite(
        "target.stages",
        params.targets.iter().flat_map(|x| x.iter()),
    )?;
    Ok(())
}
