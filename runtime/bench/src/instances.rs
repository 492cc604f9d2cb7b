//! The closed loops of the bench: one seeded [`Scenario`] per problem (the
//! plant, its initial state, its disturbance sequence and the setpoint
//! schedule), and the instance sequence every solver of the timing table
//! replays.
//!
//! The plant is the problem's own discrete model with a disturbance. What
//! each step hands a controller is what a flight would: the measured state,
//! the disturbance estimate, the target state of eq. 10 for the current
//! setpoint and the run-time constraints (the operating band, or the
//! polytope around the vehicle and its setpoint). For the timing table the
//! reference solver (warm-started, the spec's iterations) closes the loop
//! once ([`closed_loop`]); every solver then replays that sequence in order,
//! so its warm start is its own solution of the previous step. The
//! closed-loop table (`quality`) lets each controller close its own loop on
//! the same scenario.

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
/// The quadrotor's constant disturbance on vz per step (m/s): a thrust
/// deficit, as from a heavier payload than the linearisation's.
const QUADROTOR_SAG: f64 = -0.01;
/// Random part of the quadrotor's disturbance on its velocities (m/s) and
/// angular velocities (rad/s) per step: gusts.
const QUADROTOR_GUST: [f64; 2] = [0.005, 0.05];
/// Share of the prediction error taken into the disturbance estimate each step.
const ESTIMATE_GAIN: f64 = 0.3;

/// A controller's view of its loop: the plant's state and its estimate of
/// the disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopState {
    pub x: DVector<f64>,
    pub w_hat: DVector<f64>,
}

/// One problem's closed loop, the same for every controller: the initial
/// state, the disturbance at every step and the setpoint schedule.
#[derive(Debug, Clone)]
pub struct Scenario {
    family: Family,
    steps: usize,
    x_init: DVector<f64>,
    disturbances: Vec<DVector<f64>>,
    /// The disturbance's mean (its constant part): the exact target state.
    mean_disturbance: DVector<f64>,
    /// States that are remembered inputs (input-rate form): no disturbance.
    plant_states: Vec<bool>,
}

impl Scenario {
    /// `steps` steps of `id`'s loop, seeded (the same on every machine).
    pub fn new(id: ProblemId, problem: &Problem, steps: usize) -> Scenario {
        let family = id.family();
        let nx = problem.nx();
        let mut rng = ChaCha8Rng::seed_from_u64(0xbe9c ^ id.horizon() as u64);
        let plant_states: Vec<bool> = (0..nx).map(|i| !is_remembered_input(problem, i)).collect();
        let x_init = match family {
            Family::Masses => DVector::from_fn(nx, |i, _| {
                if i < nx / 2 {
                    rng.random_range(-1.0..=1.0)
                } else {
                    0.0
                }
            }),
            // tinympc-rs's examples/quadrotor.rs starts here: 1 m off in y,
            // tilted (rx = 0.2) and moving (vx = 0.1).
            Family::Quadrotor => {
                let mut x = DVector::zeros(nx);
                (x[1], x[3], x[6]) = (1.0, 0.2, 0.1);
                x
            }
            _ => DVector::zeros(nx),
        };
        let mean_disturbance = DVector::from_fn(nx, |i, _| match family {
            Family::Axis | Family::Planar if plant_states[i] && i % (nx / problem.axes) == 2 => {
                DRONE_BIAS
            }
            Family::Quadrotor if i == 8 => QUADROTOR_SAG,
            _ => 0.0,
        });
        let disturbances = (0..steps)
            .map(|_| {
                DVector::from_fn(nx, |i, _| {
                    if !plant_states[i] {
                        return 0.0;
                    }
                    let noise = match family {
                        Family::Masses if i >= nx / 2 => MASSES_KICK,
                        Family::Masses => return 0.0,
                        Family::Axis | Family::Planar => DRONE_NOISE,
                        Family::Quadrotor if i >= 9 => QUADROTOR_GUST[1],
                        Family::Quadrotor if i >= 6 => QUADROTOR_GUST[0],
                        Family::Quadrotor => return mean_disturbance[i],
                    };
                    mean_disturbance[i] + noise * rng.random_range(-1.0..=1.0)
                })
            })
            .collect();
        Scenario {
            family,
            steps,
            x_init,
            disturbances,
            mean_disturbance,
            plant_states,
        }
    }

    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Where every loop starts.
    pub fn start(&self) -> LoopState {
        LoopState {
            x: self.x_init.clone(),
            w_hat: DVector::zeros(self.x_init.len()),
        }
    }

    /// The setpoint in force at `step`: four legs over the loop.
    pub fn setpoint(&self, step: usize) -> DVector<f64> {
        let leg = (4 * step / self.steps.max(1)).min(3);
        match self.family {
            Family::Axis => DVector::from_element(1, [1.5, -1.0, 0.5, 0.0][leg]),
            Family::Planar => {
                let (x, y) = [(1.5, 1.0), (-1.0, 0.5), (0.5, -1.0), (0.0, 0.0)][leg];
                DVector::from_vec(vec![x, y])
            }
            Family::Masses => DVector::zeros(1),
            // The first leg is tinympc-rs's example's reference (z = 2).
            Family::Quadrotor => {
                let p = [
                    [0.0, 0.0, 2.0],
                    [1.0, -1.0, 1.0],
                    [-1.0, 0.5, 0.5],
                    [0.0; 3],
                ][leg];
                DVector::from_row_slice(&p)
            }
        }
    }

    /// The target state exact knowledge of the disturbance's mean gives for
    /// the setpoint at `step` (eq. 10; zero for a regulation problem): what
    /// the closed-loop cost measures the plant against.
    pub fn exact_target(&self, problem: &Problem, step: usize) -> DVector<f64> {
        if !problem.tracking {
            return DVector::zeros(problem.nx());
        }
        fastmpc_codegen::instance::target::target_state(
            problem,
            &self.setpoint(step),
            &self.mean_disturbance,
        )
    }

    /// What a controller in `state` is handed at `step`.
    pub fn instance(&self, problem: &Problem, step: usize, state: &LoopState) -> Instance {
        let setpoint = self.setpoint(step);
        let mut params = Params::zeros(problem);
        params.x0.copy_from(&state.x);
        if self.family != Family::Masses {
            params.w.copy_from(&state.w_hat);
        }
        if problem.tracking {
            params.target =
                fastmpc_codegen::instance::target::target_state(problem, &setpoint, &params.w);
        }
        set_region(self.family, problem, &mut params, &setpoint);
        Instance {
            flat: export_qp(problem, &params),
            structured: StructuredQp::new(problem, &params),
            params,
        }
    }

    /// Apply `du` at `step`: the plant moves with that step's disturbance,
    /// and the estimate takes in a share of what the model did not predict.
    pub fn advance(&self, problem: &Problem, step: usize, state: &mut LoopState, du: &[f64]) {
        let (a, b) = (&problem.model.a, &problem.model.b);
        let du = DVector::from_column_slice(du);
        let predicted = a * &state.x + b * &du + &state.w_hat;
        let next = a * &state.x + b * &du + &self.disturbances[step];
        for i in 0..next.len() {
            if self.plant_states[i] {
                state.w_hat[i] += ESTIMATE_GAIN * (next[i] - predicted[i]);
            }
        }
        state.x = next;
    }
}

/// `steps` instances of `id`'s loop closed by the reference solver (the
/// spec's iterations, warm-started): the sequence of the timing table.
pub fn closed_loop(id: ProblemId, problem: &Problem, steps: usize) -> Vec<Instance> {
    let scenario = Scenario::new(id, problem, steps);
    let mut state = scenario.start();
    let mut controller = ReferenceSolver::new(problem);
    (0..steps)
        .map(|step| {
            let instance = scenario.instance(problem, step, &state);
            let _ = controller.solve(&instance.params);
            let du = controller.z().as_slice()[..problem.nu()].to_vec();
            scenario.advance(problem, step, &mut state, &du);
            instance
        })
        .collect()
}

/// Whether state `i` is a remembered input of the input-rate form (no plant
/// disturbance acts on it).
pub fn is_remembered_input(problem: &Problem, i: usize) -> bool {
    if !problem.input_rate {
        return false;
    }
    let per_axis = problem.nx() / problem.axes;
    let inputs_per_axis = problem.nu() / problem.axes;
    i % per_axis >= per_axis - inputs_per_axis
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
        Family::Masses | Family::Quadrotor => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every loop of a scenario starts alike, the same controller closes the
    /// same loop twice, and the plant follows x+ = A x + B du + d(k).
    #[test]
    fn the_scenario_is_the_same_for_every_loop() {
        for id in ProblemId::SHIPPED {
            let problem = id.load().expect("the bench spec");
            let scenario = Scenario::new(id, &problem, 8);
            assert_eq!(scenario.start(), Scenario::new(id, &problem, 8).start());
            let (first, second) = (closed_loop(id, &problem, 8), closed_loop(id, &problem, 8));
            for (a, b) in first.iter().zip(&second) {
                assert_eq!(a.params.x0, b.params.x0, "{}", id.key());
            }
            let mut state = scenario.start();
            let du = vec![0.1; problem.nu()];
            let x = state.x.clone();
            scenario.advance(&problem, 0, &mut state, &du);
            let expected = &problem.model.a * &x
                + &problem.model.b * DVector::from_column_slice(&du)
                + &scenario.disturbances[0];
            assert_eq!(state.x, expected, "{}", id.key());
        }
    }
}
