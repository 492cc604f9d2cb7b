//! One simulated flight: vehicle (1 ms RK4), position fixes and state
//! estimation at 100 Hz, the controller at 20 Hz, and the measures the
//! `fly` command reports.

use std::time::Duration;

use fastmpc_control::controller::{
    ControllerConfig, OrthogonalController, PolygonController, StepReport,
};
use fastmpc_control::estimator::{AxisEstimate, AxisKalman, EstimatorConfig};
use fastmpc_control::mpc::{AxisMpc, PlanarMpc};
use fastmpc_control::polygon::PolygonConfig;
use fastmpc_control::vehicle::AxisDynamics;
use fastmpc_control::{Rect, Segment, Vec2};
use serde::Serialize;

use crate::scenario::Scenario;
use crate::sim::{PositionSensor, Vehicle};
use crate::solvers::{self, HORIZON, SolverKind, Timed};

/// Integration step of the vehicle (s).
pub const SIM_DT: f64 = 0.001;
/// Integration steps per position fix (100 Hz).
pub const STEPS_PER_FIX: usize = 10;
/// Position fixes per control step (20 Hz).
pub const FIXES_PER_CONTROL: usize = 5;
/// Control period (s).
pub const CONTROL_DT: f64 = SIM_DT * (STEPS_PER_FIX * FIXES_PER_CONTROL) as f64;

/// The paper's two convexifiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convexifier {
    Orthogonal,
    Polygon,
}

impl Convexifier {
    pub fn name(self) -> &'static str {
        match self {
            Convexifier::Orthogonal => "orthogonal",
            Convexifier::Polygon => "polygon",
        }
    }
}

/// How to fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightOptions {
    pub convexifier: Convexifier,
    pub controller: ControllerConfig,
    pub shape: PolygonConfig,
    /// End the flight this long after the target is first reached (None: fly the whole duration).
    pub stop_after_reached_s: Option<f64>,
    pub solver: SolverKind,
}

impl FlightOptions {
    pub fn new(convexifier: Convexifier) -> Self {
        FlightOptions {
            convexifier,
            controller: ControllerConfig::default(),
            shape: PolygonConfig::default(),
            stop_after_reached_s: Some(3.0),
            solver: SolverKind::Generated,
        }
    }
}

/// The stage-1 operating region of a control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Region {
    Rect(Rect),
    Quad([Vec2; 4]),
}

/// One control step's record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// True position and ground velocity.
    pub position: Vec2,
    pub velocity: Vec2,
    pub estimate: Vec2,
    pub setpoint: Vec2,
    pub u: Vec2,
    pub prediction_error: Option<Vec2>,
    pub solve_us: f64,
    pub bad_solves: u32,
    pub region: Region,
}

/// The `fly` command's measures of one flight (also its JSON form).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightSummary {
    pub convexifier: String,
    pub reached: bool,
    pub time_to_target_s: Option<f64>,
    /// Entries into a true (uninflated) obstacle or out of the arena.
    pub collisions: u32,
    /// Smallest distance from the vehicle to a true obstacle.
    pub min_clearance_m: f64,
    /// Largest ground speed along either axis, the quantity the |v| <= limit bound constrains.
    pub max_speed_mps: f64,
    /// Solve time per control step (both axis solves for the orthogonal convexifier).
    pub solve_us_mean: f64,
    pub solve_us_peak: f64,
    pub bad_statuses: u32,
}

/// A flown flight.
#[derive(Debug, Clone)]
pub struct FlightLog {
    pub convexifier: Convexifier,
    pub samples: Vec<Sample>,
    pub summary: FlightSummary,
    /// True position at every position fix (100 Hz), for the route plot.
    pub track: Vec<Vec2>,
}

/// A controller with its obstacles, as the flight loop drives it.
trait Autopilot {
    fn step(&mut self, estimate: [AxisEstimate; 2], target: Vec2) -> (StepReport, Region);
    fn take_solve_time(&mut self) -> Duration;
}

struct OrthogonalPilot<S: AxisMpc<H>, const H: usize> {
    controller: OrthogonalController<Timed<S>, H>,
    obstacles: Vec<Rect>,
}

impl<S: AxisMpc<H>, const H: usize> Autopilot for OrthogonalPilot<S, H> {
    fn step(&mut self, estimate: [AxisEstimate; 2], target: Vec2) -> (StepReport, Region) {
        let report = self.controller.step(estimate, target, &self.obstacles);
        let rect = self
            .controller
            .region()
            .map(|r| r.rect)
            .unwrap_or(Rect::new(Vec2::ZERO, Vec2::ZERO));
        (report, Region::Rect(rect))
    }

    fn take_solve_time(&mut self) -> Duration {
        self.controller
            .solvers
            .iter_mut()
            .map(Timed::take_elapsed)
            .sum()
    }
}

struct PolygonPilot<S: PlanarMpc<H>, const H: usize> {
    controller: PolygonController<Timed<S>, H>,
    faces: Vec<Segment>,
}

impl<S: PlanarMpc<H>, const H: usize> Autopilot for PolygonPilot<S, H> {
    fn step(&mut self, estimate: [AxisEstimate; 2], target: Vec2) -> (StepReport, Region) {
        let (report, regions) = self.controller.step(estimate, target, &self.faces);
        (report, Region::Quad(regions.stages[0].vertices))
    }

    fn take_solve_time(&mut self) -> Duration {
        self.controller.solver.take_elapsed()
    }
}

/// Fly `scenario` with the solvers `options.solver` names ([`crate::solvers`]).
pub fn fly(scenario: &Scenario, options: &FlightOptions) -> FlightLog {
    match options.convexifier {
        Convexifier::Orthogonal => fly_orthogonal::<_, HORIZON>(
            scenario,
            [solvers::axis_solver(), solvers::axis_solver()],
            options,
        ),
        Convexifier::Polygon => {
            fly_polygon::<_, HORIZON>(scenario, solvers::planar_solver(), options)
        }
    }
}

/// Fly with the orthogonal convexifier and the given per-axis solvers.
pub fn fly_orthogonal<S: AxisMpc<H>, const H: usize>(
    scenario: &Scenario,
    solvers: [S; 2],
    options: &FlightOptions,
) -> FlightLog {
    let [sx, sy] = solvers;
    let mut pilot = OrthogonalPilot {
        controller: OrthogonalController::new(
            [Timed::new(sx), Timed::new(sy)],
            scenario.flyable_arena(),
            options.controller,
        ),
        obstacles: scenario.inflated_rectangles(),
    };
    run(scenario, Convexifier::Orthogonal, options, &mut pilot)
}

/// Fly with the polygon convexifier and the given planar solver.
pub fn fly_polygon<S: PlanarMpc<H>, const H: usize>(
    scenario: &Scenario,
    solver: S,
    options: &FlightOptions,
) -> FlightLog {
    let shape = PolygonConfig {
        sensing_radius: scenario.sensing_radius_m,
        ..options.shape
    };
    let mut pilot = PolygonPilot {
        controller: PolygonController::new(Timed::new(solver), shape, options.controller),
        faces: scenario.inflated_faces(),
    };
    run(scenario, Convexifier::Polygon, options, &mut pilot)
}

fn run(
    scenario: &Scenario,
    convexifier: Convexifier,
    options: &FlightOptions,
    pilot: &mut dyn Autopilot,
) -> FlightLog {
    let dynamics = AxisDynamics::AR_DRONE;
    let mut vehicle = Vehicle::new(scenario.start, dynamics, scenario.disturbance);
    let mut sensor = PositionSensor::new(scenario.position_noise_m, scenario.seed);
    let estimator_config = EstimatorConfig {
        dt: SIM_DT * STEPS_PER_FIX as f64,
        position_std: scenario.position_noise_m,
        ..EstimatorConfig::default()
    };
    let mut filters = [
        AxisKalman::new(&dynamics, &estimator_config),
        AxisKalman::new(&dynamics, &estimator_config),
    ];
    let mut estimate = [AxisEstimate::default(); 2];
    let mut command = Vec2::ZERO;
    let mut samples = Vec::new();
    let mut track = Vec::new();
    let steps = (scenario.duration_s / SIM_DT).round() as usize;
    let mut reached_at: Option<f64> = None;
    let mut collisions = 0;
    let mut colliding = false;
    let mut min_clearance = f64::INFINITY;
    let mut max_speed: f64 = 0.0;
    let mut bad_statuses = 0;
    let arena = scenario.arena;
    for i in 0..=steps {
        let t = i as f64 * SIM_DT;
        let position = vehicle.position();
        if i % STEPS_PER_FIX == 0 {
            track.push(position);
            let fix = sensor.measure(position);
            let limit = dynamics.saturation;
            for axis in 0..2 {
                let applied = command.get(axis).clamp(-limit, limit);
                estimate[axis] = filters[axis].update(fix.get(axis), applied);
            }
            if i % (STEPS_PER_FIX * FIXES_PER_CONTROL) == 0 {
                let (report, region) = pilot.step(estimate, scenario.target);
                let solve = pilot.take_solve_time();
                command = report.u;
                bad_statuses += report.bad_solves;
                samples.push(Sample {
                    t,
                    position,
                    velocity: vehicle.ground_velocity(),
                    estimate: Vec2::new(estimate[0].p, estimate[1].p),
                    setpoint: report.setpoint,
                    u: report.u,
                    prediction_error: report.prediction_error,
                    solve_us: solve.as_secs_f64() * 1e6,
                    bad_solves: report.bad_solves,
                    region,
                });
            }
        }
        let inside = scenario.obstacles.iter().any(|o| o.contains(position))
            || !arena.contains_strictly(position);
        if inside && !colliding {
            collisions += 1;
        }
        colliding = inside;
        let clearance = scenario
            .obstacles
            .iter()
            .map(|o| o.distance(position))
            .fold(f64::INFINITY, f64::min);
        min_clearance = min_clearance.min(clearance);
        let v = vehicle.ground_velocity();
        max_speed = max_speed.max(v.x.abs()).max(v.y.abs());
        if reached_at.is_none()
            && (position - scenario.target).norm() <= scenario.target_tolerance_m
        {
            reached_at = Some(t);
        }
        if let (Some(r), Some(after)) = (reached_at, options.stop_after_reached_s)
            && t >= r + after
        {
            break;
        }
        vehicle.step(command, SIM_DT);
    }
    let solve: Vec<f64> = samples.iter().map(|s| s.solve_us).collect();
    let summary = FlightSummary {
        convexifier: convexifier.name().to_string(),
        reached: reached_at.is_some(),
        time_to_target_s: reached_at,
        collisions,
        min_clearance_m: min_clearance,
        max_speed_mps: max_speed,
        solve_us_mean: solve.iter().sum::<f64>() / solve.len().max(1) as f64,
        solve_us_peak: solve.iter().copied().fold(0.0, f64::max),
        bad_statuses,
    };
    FlightLog {
        convexifier,
        samples,
        summary,
        track,
    }
}
