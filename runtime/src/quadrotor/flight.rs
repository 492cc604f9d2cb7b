//! Flights of the nonlinear quadrotor under MPC with the generated
//! `crazyflie_ltv` solver (12 states, 4 motors, T = 10, dt = 0.05 s):
//! linearised along the last plan at every step (LTV, a real-time
//! iteration: [`fastmpc_control::rti`]) or at hover once for all stages
//! (LTI, the shipped hover model as every stage's A and B). Both follow
//! the same per-stage reference with the same solver, weights and bounds.
//!
//! The controller sees the true state (no estimator: the comparison is of
//! the models). The simulated vehicle is the same rigid body as the
//! controller's model, integrated with 20 RK4 substeps per control period,
//! its motors saturated at what they can give.

use std::time::Instant;

use fastmpc_codegen::Problem;
use fastmpc_control::quadrotor::{self, Input, NU, NX, Quadrotor, State};
use fastmpc_control::rti::{self, Linearisation, Pattern};
use fastmpc_generated::crazyflie_ltv::{self as solver, Params, Solver, StatusCode};
use serde::Serialize;

use super::scenario::{Manoeuvre, QuadrotorScenario};
use crate::flight::CodeCounts;

/// The shipped LTV spec the flights solve with.
pub const LTV_SPEC: &str = include_str!("../../../generated/models/crazyflie_ltv.toml");
pub const LTV_SPEC_NAME: &str = "generated/models/crazyflie_ltv.toml";

/// Control period: the spec's sampling time.
pub const DT: f64 = 0.05;
/// Horizon of the spec.
pub const T: usize = solver::HORIZON;
/// RK4 substeps of the simulated vehicle per control period.
const SIM_SUBSTEPS: usize = 20;

/// How the controller models the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// Linearised along the last plan at every step, one A(k), B(k) per stage.
    Ltv,
    /// The hover linearisation for every stage and every step.
    Lti,
}

impl ModelKind {
    pub const BOTH: [ModelKind; 2] = [ModelKind::Ltv, ModelKind::Lti];

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Ltv => "LTV (relinearised)",
            ModelKind::Lti => "LTI (hover)",
        }
    }

    pub fn key(self) -> &'static str {
        match self {
            ModelKind::Ltv => "ltv",
            ModelKind::Lti => "lti",
        }
    }
}

/// A flight's measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuadrotorSummary {
    pub scenario: String,
    pub manoeuvre: String,
    pub model: ModelKind,
    /// Control steps flown.
    pub steps: usize,
    /// RMS and largest distance of the true position from the reference's (m).
    pub rms_position_error_m: f64,
    pub max_position_error_m: f64,
    /// Distance at the end of the flight (m).
    pub final_position_error_m: f64,
    /// Sum over the control steps of the spec's stage cost at the true
    /// state and the applied input: `(x - xS)' Q (x - xS) + u' R u`.
    pub closed_loop_cost: f64,
    /// Largest tilt of the body from upright (deg).
    pub max_tilt_deg: f64,
    /// Whether every state of the flight is finite.
    pub finite: bool,
    pub status_codes: CodeCounts,
    /// Mean wall time of linearisation and solve per step (us).
    pub step_us_mean: f64,
}

/// A flight: the summary and the sampled trajectory (one entry per control step).
#[derive(Debug, Clone)]
pub struct QuadrotorFlight {
    pub summary: QuadrotorSummary,
    pub times: Vec<f64>,
    pub states: Vec<State>,
    pub reference: Vec<State>,
    pub inputs: Vec<Input>,
}

/// The reference state at time `t`: position and velocity of the
/// manoeuvre, the attitude that points the thrust along its acceleration
/// (with gravity; no yaw), no body rates.
pub fn reference_state(manoeuvre: &Manoeuvre, gravity: f64, t: f64) -> State {
    let mut x = [0.0; NX];
    if let Manoeuvre::FigureEight { size_m, period_s } = *manoeuvre {
        let w = 2.0 * std::f64::consts::PI / period_s;
        let (s1, c1) = (w * t).sin_cos();
        let (s2, c2) = (2.0 * w * t).sin_cos();
        x[0] = size_m * s1;
        x[1] = 0.5 * size_m * s2;
        x[6] = size_m * w * c1;
        x[7] = size_m * w * c2;
        let acc = [-size_m * w * w * s1, -2.0 * size_m * w * w * s2];
        // Thrust direction n = (ax, ay, g) / |.|; the rotation from e3 to n
        // has the attitude parameters (-ny, nx, 0) / (1 + nz).
        let norm = (acc[0] * acc[0] + acc[1] * acc[1] + gravity * gravity).sqrt();
        let n = [acc[0] / norm, acc[1] / norm, gravity / norm];
        x[3] = -n[1] / (1.0 + n[2]);
        x[4] = n[0] / (1.0 + n[2]);
    }
    x
}

/// The state a scenario starts in.
pub fn initial_state(scenario: &QuadrotorScenario, gravity: f64) -> State {
    match scenario.manoeuvre {
        Manoeuvre::LargeAttitude { roll, pitch } => {
            // Roll about x, then pitch about the rolled y (compose the
            // quaternions [cos, sin axis] and divide by the scalar part).
            let (sr, cr) = (0.5 * roll).sin_cos();
            let (sp, cp) = (0.5 * pitch).sin_cos();
            // q = q_roll * q_pitch (Hamilton).
            let qw = cr * cp;
            let qv = [sr * cp, cr * sp, sr * sp];
            let mut x = [0.0; NX];
            for i in 0..3 {
                x[3 + i] = qv[i] / qw;
            }
            x
        }
        Manoeuvre::FigureEight { .. } => reference_state(&scenario.manoeuvre, gravity, 0.0),
    }
}

/// The pattern of the solver's run-time A and B, from the shipped spec.
pub fn solver_pattern(problem: &Problem) -> Pattern {
    let mut p = Pattern {
        a: [[false; NX]; NX],
        b: [[false; NU]; NX],
    };
    for i in 0..NX {
        for j in 0..NX {
            p.a[i][j] = problem.runtime.pattern_a[i * NX + j];
        }
        for j in 0..NU {
            p.b[i][j] = problem.runtime.pattern_b[i * NU + j];
        }
    }
    p
}

/// The shipped LTV spec's problem.
pub fn ltv_problem() -> Problem {
    fastmpc_codegen::spec::parse(LTV_SPEC, LTV_SPEC_NAME).expect("the shipped LTV spec is valid")
}

/// Fly `scenario` with the controller model `kind` and the spec's Newton
/// iterations per solve.
pub fn fly(scenario: &QuadrotorScenario, kind: ModelKind) -> QuadrotorFlight {
    fly_with_iterations(scenario, kind, solver::ITERATIONS)
}

/// As [`fly`] with `iterations` Newton iterations per solve (at most the
/// solver's `MAX_ITERATIONS`).
pub fn fly_with_iterations(
    scenario: &QuadrotorScenario,
    kind: ModelKind,
    iterations: usize,
) -> QuadrotorFlight {
    let problem = ltv_problem();
    let pattern = solver_pattern(&problem);
    let q: Vec<f64> = (0..NX).map(|i| problem.q[(i, i)]).collect();
    let r: Vec<f64> = (0..NU).map(|i| problem.r[(i, i)]).collect();
    let model = Quadrotor::crazyflie(scenario.drag_per_s);
    let truth = Quadrotor {
        substeps: SIM_SUBSTEPS,
        ..model
    };
    let steps = (scenario.duration_s / DT).round() as usize;

    let mut solver = Box::new(Solver::new());
    let mut params = Box::new(Params::zeroed());
    let mut lin = Box::new(Linearisation::<T>::zeroed());
    let mut plan: [Input; T] = [[0.0; NU]; T];
    let mut counts = CodeCounts::default();
    let mut x = initial_state(scenario, model.gravity);
    let mut flight = QuadrotorFlight {
        summary: QuadrotorSummary {
            scenario: scenario.name.clone(),
            manoeuvre: scenario.manoeuvre.name().to_string(),
            model: kind,
            steps,
            rms_position_error_m: 0.0,
            max_position_error_m: 0.0,
            final_position_error_m: 0.0,
            closed_loop_cost: 0.0,
            max_tilt_deg: 0.0,
            finite: true,
            status_codes: CodeCounts::default(),
            step_us_mean: 0.0,
        },
        times: Vec::with_capacity(steps + 1),
        states: Vec::with_capacity(steps + 1),
        reference: Vec::with_capacity(steps + 1),
        inputs: Vec::with_capacity(steps),
    };
    let mut busy = 0.0;
    for step in 0..steps {
        let t = step as f64 * DT;
        let started = Instant::now();
        params.x0 = x;
        params.w = [0.0; NX];
        for k in 0..T {
            let goal = reference_state(&scenario.manoeuvre, model.gravity, t + (k + 1) as f64 * DT);
            params.target[k] = goal;
        }
        match kind {
            ModelKind::Ltv => {
                rti::linearise(&model, DT, &x, &plan, &pattern, &mut lin);
                params.a = lin.a;
                params.b = lin.b;
                for k in 0..T {
                    for i in 0..NX {
                        params.target[k][i] -= lin.offset[k][i];
                    }
                }
            }
            ModelKind::Lti => {
                params.a = [solver::A; T];
                params.b = [solver::B; T];
            }
        }
        let status = solver.solve_with_iterations(&params, iterations);
        count(&mut counts, status.code);
        let u = if status.is_good() {
            plan = rti::shift(&solver.inputs());
            solver.first_input()
        } else {
            // The last plan's next input; a plan that is not finite is dropped.
            let u = plan[0];
            plan = rti::shift(&plan);
            if u.iter().all(|v| v.is_finite()) {
                u
            } else {
                plan = [[0.0; NU]; T];
                [0.0; NU]
            }
        };
        busy += started.elapsed().as_secs_f64();

        let goal = reference_state(&scenario.manoeuvre, model.gravity, t);
        record(&mut flight, t, &x, &goal, &q, &r, Some(&u));
        x = truth.step(&x, &truth.saturate(&u), DT);
    }
    let t_end = steps as f64 * DT;
    let goal = reference_state(&scenario.manoeuvre, model.gravity, t_end);
    record(&mut flight, t_end, &x, &goal, &q, &r, None);

    let errors: Vec<f64> = flight
        .states
        .iter()
        .zip(&flight.reference)
        .map(|(x, g)| position_error(x, g))
        .collect();
    let s = &mut flight.summary;
    s.rms_position_error_m =
        (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    s.max_position_error_m = errors.iter().copied().fold(0.0, f64::max);
    s.final_position_error_m = errors.last().copied().unwrap_or(0.0);
    s.finite = flight.states.iter().flatten().all(|v| v.is_finite());
    s.status_codes = counts;
    s.step_us_mean = busy / steps.max(1) as f64 * 1e6;
    flight
}

/// Append one sample; the stage cost counts only where an input was applied.
fn record(
    flight: &mut QuadrotorFlight,
    t: f64,
    x: &State,
    goal: &State,
    q: &[f64],
    r: &[f64],
    u: Option<&Input>,
) {
    let s = &mut flight.summary;
    if let Some(u) = u {
        let state: f64 = (0..NX).map(|i| q[i] * (x[i] - goal[i]).powi(2)).sum();
        let input: f64 = (0..NU).map(|i| r[i] * u[i] * u[i]).sum();
        s.closed_loop_cost += state + input;
        flight.inputs.push(*u);
    }
    let tilt = quadrotor::tilt(&[x[3], x[4], x[5]]).to_degrees();
    if tilt.is_finite() {
        s.max_tilt_deg = s.max_tilt_deg.max(tilt);
    }
    flight.times.push(t);
    flight.states.push(*x);
    flight.reference.push(*goal);
}

/// Distance between the positions of two states (m).
pub fn position_error(x: &State, goal: &State) -> f64 {
    ((x[0] - goal[0]).powi(2) + (x[1] - goal[1]).powi(2) + (x[2] - goal[2]).powi(2)).sqrt()
}

fn count(c: &mut CodeCounts, code: StatusCode) {
    match code {
        StatusCode::Ok => c.ok += 1,
        StatusCode::PrimalResidual => c.primal_residual += 1,
        StatusCode::ResidualGrew => c.residual_grew += 1,
        StatusCode::Stalled => c.stalled += 1,
        StatusCode::NotFinite => c.not_finite += 1,
        StatusCode::InvalidParams => c.invalid_params += 1,
        StatusCode::HardRowBroken => c.hard_row_broken += 1,
    }
}
