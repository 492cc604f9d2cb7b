//! Offset-free tracking (paper eq. 10 and the disturbance estimate from the
//! prediction error): the target state satisfies its equations, and a
//! constant disturbance leaves at most 1 cm of steady-state error with the
//! estimate, clearly more without it.

use fastmpc::flight::{Convexifier, FlightLog, FlightOptions, fly};
use fastmpc::scenario::Scenario;
use fastmpc::solvers::SolverChoice;
use fastmpc_control::Vec2;
use fastmpc_control::mpc::{Model, Mpc};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `max |(I - A) xS - w|` and `max |C xS - r|` over random setpoints and
/// disturbances (zero on the rows of the known input states).
fn eq10_residuals<const NX: usize, const NU: usize, const NY: usize, const H: usize, S>(
    solver: &S,
    seed: u64,
) -> (f64, f64)
where
    S: Mpc<NX, NU, NY, H>,
{
    let Model { a, c, .. } = *solver.model();
    let exact: Vec<bool> = (0..NX)
        .map(|i| (0..NX).all(|j| a[i][j] == if i == j { 1.0 } else { 0.0 }))
        .collect();
    assert!(
        exact.iter().any(|&e| e),
        "the input-rate model holds the input in its state"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut dynamics, mut output) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let r: [f64; NY] = std::array::from_fn(|_| rng.random_range(-5.0..5.0));
        let w: [f64; NX] = std::array::from_fn(|i| {
            if exact[i] {
                0.0
            } else {
                rng.random_range(-0.05..0.05)
            }
        });
        let xs = solver.target_state(&r, &w);
        for i in 0..NX {
            let lhs: f64 = xs[i] - (0..NX).map(|j| a[i][j] * xs[j]).sum::<f64>();
            dynamics = dynamics.max((lhs - w[i]).abs());
        }
        for i in 0..NY {
            let y: f64 = (0..NX).map(|j| c[i][j] * xs[j]).sum();
            output = output.max((y - r[i]).abs());
        }
    }
    (dynamics, output)
}

#[test]
fn target_state_satisfies_eq_10() {
    let solvers = SolverChoice::GENERATED;
    let (d, o) = eq10_residuals(&solvers.axis().expect("a solver"), 1);
    assert!(
        d <= 1e-12 && o <= 1e-12,
        "axis: dynamics {d:e}, output {o:e}"
    );
    let (d, o) = eq10_residuals(&solvers.planar().expect("a solver"), 2);
    assert!(
        d <= 1e-12 && o <= 1e-12,
        "planar: dynamics {d:e}, output {o:e}"
    );
}

fn hover_scenario(disturbance: &str) -> Scenario {
    let text = format!(
        r#"
name = "hover"
duration_s = 25.0
start = [2.2, 2.3]
target = [2.5, 2.5]
sensing_radius_m = 2.0
margin_m = 0.125
velocity_limit_mps = 0.5
[arena]
min = [0.0, 0.0]
max = [5.0, 5.0]
[noise]
position_std_m = 0.001
seed = 7
[disturbance]
{disturbance}
"#
    );
    Scenario::parse(&text, "hover.toml").expect("a valid scenario")
}

/// Distance from the target of the mean true position over the last 5 s.
fn steady_state_error(log: &FlightLog, target: Vec2) -> f64 {
    let end = log.samples.last().expect("samples").t;
    let tail: Vec<Vec2> = log
        .samples
        .iter()
        .filter(|s| s.t >= end - 5.0)
        .map(|s| s.position)
        .collect();
    let n = tail.len() as f64;
    let mean = tail.iter().fold(Vec2::ZERO, |m, p| m + *p) * (1.0 / n);
    (mean - target).norm()
}

fn hover(scenario: &Scenario, convexifier: Convexifier, estimate: bool) -> f64 {
    let mut options = FlightOptions::new(convexifier);
    options.stop_after_reached_s = None;
    options.controller.disturbance_estimate = estimate;
    let log = fly(scenario, &options).expect("a flight");
    assert_eq!(log.summary.collisions, 0);
    let e = steady_state_error(&log, scenario.target);
    println!("{} estimate {estimate}: {e} m", convexifier.name());
    e
}

/// On the orthogonal convexifier the hover error is at most 1 cm with the
/// disturbance estimate, and at least 1.5 cm and ten times that without.
fn orthogonal_needs_the_estimate(scenario: &Scenario) {
    let with = hover(scenario, Convexifier::Orthogonal, true);
    let without = hover(scenario, Convexifier::Orthogonal, false);
    assert!(with <= 0.01, "with the estimate: {with} m");
    assert!(
        without >= 0.015 && without >= 10.0 * with,
        "without the estimate: {without} m (with: {with} m)"
    );
}

#[test]
fn wind_is_rejected_with_the_disturbance_estimate_only() {
    let scenario = hover_scenario("wind_mps = [0.3, -0.25]");
    orthogonal_needs_the_estimate(&scenario);
    let polygon = hover(&scenario, Convexifier::Polygon, true);
    assert!(polygon <= 0.01, "polygon, with the estimate: {polygon} m");
}

#[test]
fn push_and_gain_error_are_rejected_with_the_disturbance_estimate() {
    let scenario = hover_scenario("acceleration_mps2 = [-0.3, 0.2]\ngain_error = 0.15");
    orthogonal_needs_the_estimate(&scenario);
}
