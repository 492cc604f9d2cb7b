//! Which params a solver accepts: the rules of the generated `check_params`
//! (`describe/solver/check.rs`) for bounds, and for the run-time model,
//! weights and targets.

use nalgebra::{DMatrix, DVector};

use super::{ReferenceSolver, max_as_emitted, min_as_emitted};
use crate::instance::params::Params;
use crate::spec::problem::{Problem, Value};

impl ReferenceSolver {
    /// Whether `params` can be solved for (the rules of the generated
    /// `check_params`, `describe/solver/check.rs`): every value finite, the
    /// largest hard lower bound of each variable with a run-time side below
    /// its smallest hard upper bound, and every soft box with both sides at
    /// run time with lower <= upper.
    pub fn check_params(&self, params: &Params) -> bool {
        let finite = params
            .x0
            .iter()
            .chain(params.w.iter())
            .chain(params.target.iter())
            .chain(params.bounds.iter())
            .chain(
                params
                    .polytopes
                    .iter()
                    .flatten()
                    .flat_map(|st| st.a.iter().chain(st.b.iter())),
            )
            .all(|v| v.is_finite());
        if !finite || !runtime_values_ok(&self.problem, params) {
            return false;
        }
        let value = |v: Value| match v {
            Value::Fixed(c) => c,
            Value::Bound { slot, negate } => {
                if negate {
                    -params.bounds[slot]
                } else {
                    params.bounds[slot]
                }
            }
            Value::Polytope { .. } => f64::NAN,
        };
        let hard_ok = self
            .problem
            .hard_boxes_with_runtime_sides()
            .into_iter()
            .all(|(_, lowers, uppers)| {
                let lower = lowers.iter().map(|&v| -value(v)).reduce(max_as_emitted);
                let upper = uppers.iter().map(|&v| value(v)).reduce(min_as_emitted);
                match (lower, upper) {
                    (Some(l), Some(u)) => u - l > 0.0,
                    _ => true,
                }
            });
        hard_ok
            && self
                .problem
                .soft_runtime_bound_pairs()
                .into_iter()
                .all(|(lo, hi)| params.bounds[lo] <= params.bounds[hi])
    }
}

/// The rules of the run-time model and weights (`describe/solver/check.rs`):
/// every value finite, the entries of `A` and `B` outside their pattern
/// exactly 0, each `q`, `r` and `qf` entry > 0 where the spec's weight is
/// > 0 and exactly 0 where it is 0 (a structural zero of the solver).
pub fn runtime_values_ok(problem: &Problem, params: &Params) -> bool {
    runtime_value_refused(problem, params).is_none()
}

/// The first params field [`runtime_values_ok`] refuses (`a`, `b`, `q`, `r`,
/// `qf`, `target`), if any.
pub fn runtime_value_refused(problem: &Problem, params: &Params) -> Option<&'static str> {
    use crate::spec::problem::ModelMatrix;
    let rt = &problem.runtime;
    for (key, m, list) in [
        ("a", ModelMatrix::A, &params.a),
        ("b", ModelMatrix::B, &params.b),
    ] {
        if !rt.has(m) {
            continue;
        }
        let pattern = rt.pattern(m);
        for mat in list {
            // row-major, as the pattern
            let refused = mat
                .transpose()
                .iter()
                .zip(pattern)
                .any(|(&v, &inside)| !v.is_finite() || !(inside || v == 0.0));
            if refused {
                return Some(key);
            }
        }
    }
    // > 0 where the spec's weight is, else a structural zero: exactly 0.
    let positive = |values: &DVector<f64>, nominal: &DMatrix<f64>| {
        values.iter().enumerate().all(|(i, &v)| {
            if nominal[(i, i)] > 0.0 {
                v > 0.0 && v.is_finite()
            } else {
                v == 0.0
            }
        })
    };
    for (key, on, values, nominal) in [
        ("q", rt.q, &params.q, &problem.q),
        ("r", rt.r, &params.r, &problem.r),
        ("qf", rt.qf, &params.qf, &problem.qf),
    ] {
        if on && !positive(values, nominal) {
            return Some(key);
        }
    }
    if params
        .targets
        .iter()
        .flat_map(|t| t.iter())
        .any(|v| !v.is_finite())
    {
        return Some("target");
    }
    None
}
