//! The solver's parameters, in their fixed order: the state, disturbance and
//! target, then whatever the spec makes run-time (bounds, polytopes, the
//! model, the weights).

use super::Params;
use crate::describe::ir::*;
use crate::describe::solver::{ModelParams, WeightParams};
use crate::describe::trace::Tracer;
use crate::spec::problem::{ModelMatrix, Problem};

/// The parameters of a solve, declared in their fixed order.
pub(super) fn params(t: &mut Tracer, problem: &Problem) -> Params {
    let (nx, th) = (problem.nx(), problem.horizon);
    let x0 = t.param(
        ParamKind::X0,
        "x0",
        "current state x(0)",
        ParamShape::Vector(nx),
    );
    let w = t.param(
        ParamKind::Disturbance,
        "w",
        "disturbance estimate w added to every predicted step",
        ParamShape::Vector(nx),
    );
    let target = if problem.runtime.per_stage_reference {
        t.param(
            ParamKind::Target,
            "target",
            "target state xS(k) of the tracking cost per stage k = 1..=T (index k-1; eq. 11)",
            ParamShape::Staged {
                stages: th,
                dims: vec![nx],
            },
        )
    } else {
        t.param(
            ParamKind::Target,
            "target",
            "target state xS of the tracking cost (eq. 10, 11)",
            ParamShape::Vector(nx),
        )
    };
    let mut bounds = Vec::new();
    for (index, slot) in problem.bound_slots.iter().enumerate() {
        let name = problem.bound_param_name(index);
        bounds.push(t.param(
            ParamKind::Bound {
                slot: index,
                upper: slot.upper,
            },
            &name,
            &format!("run-time {}", slot.label),
            ParamShape::Scalar,
        ));
    }
    let mut poly_a = Vec::new();
    let mut poly_b = Vec::new();
    for (g, grp) in problem.polytopes.iter().enumerate() {
        let on: Vec<String> = grp
            .states
            .iter()
            .map(|&i| problem.state_names[i].clone())
            .collect();
        poly_a.push(t.param(
            ParamKind::PolytopeCoefficients { group: g },
            &format!("polytope{g}_a"),
            &format!(
                "per stage k = 1..=T (index k-1): {} rows of coefficients on ({})",
                grp.rows,
                on.join(", ")
            ),
            ParamShape::Staged {
                stages: th,
                dims: vec![grp.rows, grp.states.len()],
            },
        ));
        poly_b.push(t.param(
            ParamKind::PolytopeOffsets { group: g },
            &format!("polytope{g}_b"),
            &format!(
                "per stage k = 1..=T (index k-1): offsets b_i of a_i' ({}) <= b_i",
                on.join(", ")
            ),
            ParamShape::Staged {
                stages: th,
                dims: vec![grp.rows],
            },
        ));
    }
    let rt = &problem.runtime;
    let model_param = |t: &mut Tracer, m: ModelMatrix| {
        rt.has(m).then(|| {
            let (name, cols) = match m {
                ModelMatrix::A => ("a", rt.axis_nx),
                ModelMatrix::B => ("b", rt.axis_nu),
            };
            let kind = match m {
                ModelMatrix::A => ParamKind::ModelA,
                ModelMatrix::B => ParamKind::ModelB,
            };
            let outside = rt.pattern(m).iter().filter(|&&p| !p).count();
            let doc = format!(
                "run-time {} of one axis ({}x{cols}, row-major){}{}",
                name.to_uppercase(),
                rt.axis_nx,
                if rt.time_varying {
                    ", one per dynamics step k = 0..T-1"
                } else {
                    ""
                },
                if outside > 0 {
                    format!("; its {outside} entries outside the pattern must be 0")
                } else {
                    String::new()
                },
            );
            // Per solve a flat row-major array; per stage `[T][rows][cols]`.
            let shape = if rt.time_varying {
                ParamShape::Staged {
                    stages: th,
                    dims: vec![rt.axis_nx, cols],
                }
            } else {
                ParamShape::Vector(rt.axis_nx * cols)
            };
            t.param(kind, name, &doc, shape)
        })
    };
    let model = ModelParams {
        a: model_param(t, ModelMatrix::A),
        b: model_param(t, ModelMatrix::B),
    };
    let weight_param = |t: &mut Tracer, on: bool, name: &str, what: &str, n: usize| {
        on.then(|| {
            t.param(
                ParamKind::Weight,
                name,
                &format!("run-time diagonal of {what} (one axis's; every axis takes it)"),
                ParamShape::Vector(n),
            )
        })
    };
    let weights = WeightParams {
        q: weight_param(t, rt.q, "q", "the state weight Q", problem.axis_states()),
        r: weight_param(t, rt.r, "r", "the input weight R", problem.axis_inputs()),
        qf: weight_param(
            t,
            rt.qf,
            "qf",
            "the terminal weight Qf",
            problem.axis_states(),
        ),
    };
    Params {
        weights,
        x0,
        w,
        target,
        bounds,
        poly_a,
        poly_b,
        model,
    }
}
