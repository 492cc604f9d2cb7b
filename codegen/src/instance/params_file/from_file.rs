//! A parsed params file applied over the defaults: sizes checked field by
//! field, the setpoint turned into a target (eq. 10), stage forms expanded.

use nalgebra::{DMatrix, DVector};

use super::check::check_params;
use super::runtime::runtime_from_file;
use super::{
    DEFAULT_OFFSET, FieldError, ParamsFile, PolytopeEntry, VectorOrStages, bound_name, count,
    default_params,
};
use crate::instance::params::{Params, PolytopeStage};
use crate::spec::problem::{ModelMatrix, Problem};

/// Apply a parsed file over the defaults.
pub fn params_from_file(problem: &Problem, f: &ParamsFile) -> Result<Params, FieldError> {
    let (nx, ny) = (problem.nx(), problem.ny());
    let mut params = default_params(problem);
    let state_list = problem.state_names.join(", ");
    let vector =
        |field: &str, v: &[f64], n: usize, what: &str| -> Result<DVector<f64>, FieldError> {
            if v.len() != n {
                return Err(FieldError::new(
                    field.to_string(),
                    format!(
                        "expected {} ({what}), found {}",
                        count(n, "number"),
                        v.len()
                    ),
                ));
            }
            Ok(DVector::from_column_slice(v))
        };
    if let Some(x0) = &f.x0 {
        params.x0 = vector("x0", x0, nx, &format!("one per state: {state_list}"))?;
    }
    if let Some(w) = &f.w {
        params.w = vector("w", w, nx, &format!("one per state: {state_list}"))?;
    }
    runtime_from_file(problem, f, &mut params)?;
    match (&f.setpoint, &f.target) {
        (Some(_), Some(_)) => {
            return Err(FieldError::new(
                "target",
                "give either `setpoint` or `target`, not both",
            ));
        }
        (Some(_), None) | (None, Some(_)) if !problem.tracking => {
            let field = if f.setpoint.is_some() {
                "setpoint"
            } else {
                "target"
            };
            return Err(FieldError::new(
                field,
                "the problem has no tracking cost (cost.tracking = false), so it takes no setpoint or target",
            ));
        }
        (Some(sp), None) => {
            let sp = vector("setpoint", sp, ny, "one per output row of C")?;
            params.target = setpoint_target(problem, &params, &sp);
            fill_stages(problem, &mut params);
        }
        (None, Some(VectorOrStages::Vector(t))) => {
            if problem.runtime.per_stage_reference {
                return Err(FieldError::new(
                    "target",
                    format!(
                        "the spec's reference is per stage; expected {{\"stages\": [...]}} with {} states (k = 1..={})",
                        problem.horizon, problem.horizon
                    ),
                ));
            }
            params.target = vector("target", t, nx, &format!("one per state: {state_list}"))?;
        }
        (None, Some(VectorOrStages::Stages { stages })) => {
            if !problem.runtime.per_stage_reference {
                return Err(FieldError::new(
                    "target.stages",
                    "the spec's reference is one per solve; expected a list of numbers (or reference = \"per_stage\" in [cost])",
                ));
            }
            if stages.len() != problem.horizon {
                return Err(FieldError::new(
                    "target.stages",
                    format!(
                        "expected {} states (k = 1..={}), found {}",
                        problem.horizon,
                        problem.horizon,
                        stages.len()
                    ),
                ));
            }
            params.targets = stages
                .iter()
                .enumerate()
                .map(|(k, t)| {
                    vector(
                        &format!("target.stages[{k}]"),
                        t,
                        nx,
                        &format!("one per state: {state_list}"),
                    )
                })
                .collect::<Result<_, _>>()?;
        }
        (None, None) => {
            if problem.tracking {
                // The default setpoint, against the given w (and run-time A).
                let sp = DVector::from_element(ny, DEFAULT_OFFSET);
                params.target = setpoint_target(problem, &params, &sp);
                fill_stages(problem, &mut params);
            }
        }
    }

    let names: Vec<String> = (0..problem.bound_slots.len())
        .map(|s| bound_name(problem, s))
        .collect();
    for (name, &value) in &f.bounds {
        let Some(slot) = names.iter().position(|n| n == name) else {
            let expected = if names.is_empty() {
                "the problem has no run-time bounds".to_string()
            } else {
                format!("expected one of {}", names.join(", "))
            };
            return Err(FieldError::new(
                format!("bounds.{name}"),
                format!("unknown bound; {expected}"),
            ));
        };
        params.bounds[slot] = value;
    }
    for (lo, slot) in problem.bound_slots.iter().enumerate() {
        if slot.upper {
            continue;
        }
        if let Some(hi) = problem
            .bound_slots
            .iter()
            .position(|s| s.upper && s.var == slot.var)
            && params.bounds[lo] > params.bounds[hi]
        {
            return Err(FieldError::new(
                format!("bounds.{}", names[lo]),
                format!(
                    "{} = {} is above {} = {}",
                    names[lo], params.bounds[lo], names[hi], params.bounds[hi]
                ),
            ));
        }
    }

    if let Some(groups) = &f.polytopes {
        if groups.len() != problem.polytopes.len() {
            return Err(FieldError::new(
                "polytopes",
                format!(
                    "expected {} (one per polytope group of the spec), found {}",
                    count(problem.polytopes.len(), "entry"),
                    groups.len()
                ),
            ));
        }
        for (g, (entry, group)) in groups.iter().zip(&problem.polytopes).enumerate() {
            let field = format!("polytopes[{g}]");
            let (rows, dims) = (group.rows, group.states.len());
            let group_states = group
                .states
                .iter()
                .map(|&i| problem.state_names[i].as_str())
                .collect::<Vec<_>>()
                .join(", ");
            let stage =
                |field: &str, a: &[Vec<f64>], b: &[f64]| -> Result<PolytopeStage, FieldError> {
                    if a.len() != rows {
                        return Err(FieldError::new(
                            format!("{field}.a"),
                            format!(
                                "expected {rows} rows (the spec's `rows`), found {}",
                                a.len()
                            ),
                        ));
                    }
                    if let Some(i) = a.iter().position(|r| r.len() != dims) {
                        return Err(FieldError::new(
                            format!("{field}.a[{i}]"),
                            format!(
                                "expected {dims} coefficients (on {group_states}), found {}",
                                a[i].len()
                            ),
                        ));
                    }
                    if b.len() != rows {
                        return Err(FieldError::new(
                            format!("{field}.b"),
                            format!("expected {rows} offsets, found {}", b.len()),
                        ));
                    }
                    Ok(PolytopeStage {
                        a: DMatrix::from_fn(rows, dims, |i, j| a[i][j]),
                        b: DVector::from_column_slice(b),
                    })
                };
            params.polytopes[g] = match entry {
                PolytopeEntry {
                    a: Some(a),
                    b: Some(b),
                    stages: None,
                } => vec![stage(&field, a, b)?; problem.horizon],
                PolytopeEntry {
                    a: None,
                    b: None,
                    stages: Some(stages),
                } => {
                    if stages.len() != problem.horizon {
                        return Err(FieldError::new(
                            format!("{field}.stages"),
                            format!(
                                "expected {} entries (stages k = 1..={}), found {}",
                                problem.horizon,
                                problem.horizon,
                                stages.len()
                            ),
                        ));
                    }
                    stages
                        .iter()
                        .enumerate()
                        .map(|(k, s)| stage(&format!("{field}.stages[{k}]"), &s.a, &s.b))
                        .collect::<Result<_, _>>()?
                }
                _ => {
                    return Err(FieldError::new(
                        field,
                        "expected either `a` and `b` (every stage) or `stages` (one `{a, b}` per stage)",
                    ));
                }
            };
        }
    }
    check_params(problem, &params)?;
    if let Some(field) = crate::reference::runtime_value_refused(problem, &params) {
        return Err(FieldError::new(
            field,
            "a value the solver refuses (InvalidParams): expected A and B exactly 0 outside their pattern, q, r and qf > 0 where the spec's weight is > 0 and exactly 0 where it is 0, all finite",
        ));
    }
    Ok(params)
}

/// The target of a setpoint by eq. 10 with the solve's `A` (the run-time
/// one of step 0 where `A` is at run time).
fn setpoint_target(problem: &Problem, params: &Params, sp: &DVector<f64>) -> DVector<f64> {
    use crate::instance::target::{target_matrix_with, target_state_with};
    let a = params.model_matrix(problem, ModelMatrix::A, 0);
    target_state_with(&target_matrix_with(problem, &a), sp, &params.w)
}

/// A per-stage reference from one target: the same state at every stage.
pub(super) fn fill_stages(problem: &Problem, params: &mut Params) {
    if problem.runtime.per_stage_reference {
        params.targets = vec![params.target.clone(); problem.horizon];
    }
}
