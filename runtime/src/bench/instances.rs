//! A fixed sequence of realistic instances per problem, from a closed loop.
//!
//! The plant is the problem's own discrete model with a disturbance; the
//! controller is the reference solver (warm-started, the spec's iterations),
//! whose first input is applied at every step. What each step hands the
//! solver is what a flight would: the measured state, the disturbance
//! estimate, the target state of eq. 10 for the current setpoint and the
//! run-time constraints (the operating band, or the polytope around the
//! vehicle and its setpoint). Every solver then replays the same sequence in
//! order, so its warm start is its own solution of the previous step.

use fastmpc_codegen::instance::export::{FlatQp, export_qp};
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::{Params, PolytopeStage, Problem, StructuredQp};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::problems::{Family, ProblemId};

/// One MPC step's problem, in every form a solver takes.
#[derive(Debug, Clone)]
pub struct Instance {
    pub params: Params,
    /// The flat QP (Clarabel, OSQP).
    pub flat: FlatQp,
    /// The stage-structured numbers (constraint violations).
    pub structured: StructuredQp,
}

/// Margin of the operating band (axis) and of the polytope (planar) around
/// the vehicle and its setpoint, in metres.
const REGION_MARGIN: f64 = 0.5;
/// Constant disturbance of the AR.Drone's plant on the acceleration state
/// (what the disturbance estimate has to learn, eq. 10).
const DRONE_BIAS: f64 = 0.02;
/// Random part of the AR.Drone's disturbance on p, v and a.
const DRONE_NOISE: f64 = 0.002;
/// Random kicks on the masses' velocities (Wang and Boyd use uniform noise).
const MASSES_KICK: f64 = 0.25;
/// Share of the prediction error taken into the disturbance estimate each step.
const ESTIMATE_GAIN: f64 = 0.3;

/// `steps` instances of `id`'s closed loop, seeded (the same on every machine).
pub fn closed_loop(id: ProblemId, problem: &Problem, steps: usize) -> Vec<Instance> {
    let (nx, nu) = (problem.nx(), problem.nu());
    let (a, b) = (&problem.model.a, &problem.model.b);
    let mut rng = ChaCha8Rng::seed_from_u64(0xbe9c ^ id.horizon() as u64);
    let plant_states: Vec<bool> = (0..nx).map(|i| !is_remembered_input(problem, i)).collect();

    let mut x = match id.family() {
        Family::Masses => DVector::from_fn(nx, |i, _| {
            if i < nx / 2 {
                rng.random_range(-1.0..=1.0)
            } else {
                0.0
            }
        }),
        _ => DVector::zeros(nx),
    };
    let mut w_hat = DVector::zeros(nx);
    let mut controller = ReferenceSolver::new(problem);
    let mut instances = Vec::with_capacity(steps);
    for step in 0..steps {
        let setpoint = setpoint(id.family(), step, steps);
        let mut params = Params::zeros(problem);
        params.x0.copy_from(&x);
        if id.family() != Family::Masses {
            params.w.copy_from(&w_hat);
        }
        if problem.tracking {
            params.target =
                fastmpc_codegen::instance::target::target_state(problem, &setpoint, &params.w);
        }
        set_region(id.family(), problem, &mut params, &setpoint);
        let _ = controller.solve(&params);
        let du = DVector::from_column_slice(&controller.z().as_slice()[..nu]);

        let disturbance = DVector::from_fn(nx, |i, _| {
            if !plant_states[i] {
                return 0.0;
            }
            match id.family() {
                Family::Masses if i >= nx / 2 => MASSES_KICK * rng.random_range(-1.0..=1.0),
                Family::Masses => 0.0,
                _ => {
                    let per_axis = nx / problem.axes;
                    let bias = if i % per_axis == 2 { DRONE_BIAS } else { 0.0 };
                    bias + DRONE_NOISE * rng.random_range(-1.0..=1.0)
                }
            }
        });
        let predicted = a * &x + b * &du + &w_hat;
        let next = a * &x + b * &du + disturbance;
        for i in 0..nx {
            if plant_states[i] {
                w_hat[i] += ESTIMATE_GAIN * (next[i] - predicted[i]);
            }
        }
        x = next;
        instances.push(Instance {
            flat: export_qp(problem, &params),
            structured: StructuredQp::new(problem, &params),
            params,
        });
    }
    instances
}

/// Whether state `i` is a remembered input of the input-rate form (no plant
/// disturbance acts on it).
fn is_remembered_input(problem: &Problem, i: usize) -> bool {
    if !problem.input_rate {
        return false;
    }
    let per_axis = problem.nx() / problem.axes;
    let inputs_per_axis = problem.nu() / problem.axes;
    i % per_axis >= per_axis - inputs_per_axis
}

/// The setpoint schedule: four legs over the sequence.
fn setpoint(family: Family, step: usize, steps: usize) -> DVector<f64> {
    let leg = (4 * step / steps.max(1)).min(3);
    match family {
        Family::Axis => DVector::from_element(1, [1.5, -1.0, 0.5, 0.0][leg]),
        Family::Planar => {
            let (x, y) = [(1.5, 1.0), (-1.0, 0.5), (0.5, -1.0), (0.0, 0.0)][leg];
            DVector::from_vec(vec![x, y])
        }
        Family::Masses => DVector::zeros(1),
    }
}

/// The run-time constraints a convexifier would hand over: a band on p
/// holding the vehicle and its setpoint (axis), or a rectangle turning
/// slowly with the same property on (p_x, p_y) at every stage (planar).
fn set_region(family: Family, problem: &Problem, params: &mut Params, setpoint: &DVector<f64>) {
    match family {
        Family::Axis => {
            let p = params.x0[0];
            for (slot, s) in problem.bound_slots.iter().enumerate() {
                params.bounds[slot] = if s.upper {
                    p.max(setpoint[0]) + REGION_MARGIN
                } else {
                    p.min(setpoint[0]) - REGION_MARGIN
                };
            }
        }
        Family::Planar => {
            let per_axis = problem.nx() / problem.axes;
            let position = [params.x0[0], params.x0[per_axis]];
            let angle = 0.4 + 0.05 * params.x0[0];
            let normals = [[angle.cos(), angle.sin()], [-angle.sin(), angle.cos()]];
            let centre = [
                0.5 * (position[0] + setpoint[0]),
                0.5 * (position[1] + setpoint[1]),
            ];
            let dot = |n: &[f64; 2], v: [f64; 2]| n[0] * v[0] + n[1] * v[1];
            let span = [setpoint[0] - position[0], setpoint[1] - position[1]];
            let mut a = DMatrix::zeros(4, 2);
            let mut b = DVector::zeros(4);
            for (face, sign) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)]
                .iter()
                .enumerate()
            {
                let n = &normals[sign.0];
                let half = 0.5 * dot(n, span).abs() + REGION_MARGIN;
                a[(face, 0)] = sign.1 * n[0];
                a[(face, 1)] = sign.1 * n[1];
                b[face] = sign.1 * dot(n, centre) + half;
            }
            for group in &mut params.polytopes {
                for stage in group.iter_mut() {
                    *stage = PolytopeStage {
                        a: a.clone(),
                        b: b.clone(),
                    };
                }
            }
        }
        Family::Masses => {}
    }
}
