//! The default scenario flown with both convexifiers, checked against the
//! scenario's geometry directly (not through the flight's own measures),
//! and the control crate's dependency rule.

use fastmpc::flight::{Convexifier, FlightLog, FlightOptions, Planner, Region, fly};
use fastmpc::scenario::Scenario;

fn check_default_flight(convexifier: Convexifier, planner: Planner) -> FlightLog {
    let scenario = Scenario::default_scenario();
    let options = FlightOptions {
        planner,
        ..FlightOptions::new(convexifier)
    };
    let log = fly(&scenario, &options).expect("a flight");
    let s = &log.summary;
    let name = format!("{} {}", convexifier.name(), planner.name());
    assert!(s.reached, "{name}: target not reached: {s:?}");
    let reached = s.time_to_target_s.expect("reached has a time");
    assert!(reached <= 60.0, "{name}: reached only after {reached} s");

    // Independently of the flight's measures: the true track (100 Hz)
    // against the true rectangles of the default scenario and the arena.
    let rects: Vec<_> = scenario
        .obstacles
        .iter()
        .map(|o| o.bounding_box())
        .collect();
    assert!(
        scenario.obstacles.iter().all(|o| o.rectangle),
        "the default scenario is rectangles only"
    );
    let mut min_clearance = f64::INFINITY;
    for p in &log.track {
        assert!(
            p.x > scenario.arena.min.x
                && p.x < scenario.arena.max.x
                && p.y > scenario.arena.min.y
                && p.y < scenario.arena.max.y,
            "{name}: left the arena at {p:?}"
        );
        for r in &rects {
            let dx = (r.min.x - p.x).max(p.x - r.max.x).max(0.0);
            let dy = (r.min.y - p.y).max(p.y - r.max.y).max(0.0);
            let clearance = dx.hypot(dy);
            assert!(clearance > 0.0, "{name}: collision with {r:?} at {p:?}");
            min_clearance = min_clearance.min(clearance);
        }
    }
    assert_eq!(s.collisions, 0, "{name}");
    assert!(
        (s.min_clearance_m - min_clearance).abs() < 0.01,
        "{name}: {} vs {min_clearance}",
        s.min_clearance_m
    );
    // Ends at the target.
    let last = *log.track.last().expect("a flight has a track");
    assert!(
        (last - scenario.target).norm() <= 0.05,
        "{name}: ended at {last:?}"
    );
    // Speed along either axis within 0.55 m/s (the soft limit is 0.5).
    let max_speed = log
        .samples
        .iter()
        .map(|x| x.velocity.x.abs().max(x.velocity.y.abs()))
        .fold(0.0, f64::max);
    assert!(max_speed <= 0.55, "{name}: {max_speed} m/s");
    assert!(s.max_speed_mps <= 0.55, "{name}: {} m/s", s.max_speed_mps);
    assert!(
        s.max_speed_mps >= max_speed,
        "{name}: the 1 ms maximum is below the 20 Hz one"
    );
    // It did fly: it went fast somewhere.
    assert!(max_speed > 0.3, "{name}: only {max_speed} m/s");
    log
}

/// The flight's solves by status code, against the samples: every solve
/// is counted once (one per axis and step for the orthogonal convexifier,
/// one per step for the polygon one), none has a code whose plan cannot be
/// used (the default flight meets none), and the share of `primal_residual`
/// (a fixed-iteration solve not converged yet, usable) stays below 10 %.
fn assert_status_counts(log: &FlightLog, solves_per_step: u64) {
    let s = &log.summary;
    let c = &s.status_codes;
    let solves: u64 = c.named().iter().map(|(_, n)| n).sum();
    let steps = log
        .samples
        .iter()
        .filter(|x| x.region != Region::None)
        .count() as u64;
    assert_eq!(solves, steps * solves_per_step, "{c:?}");
    let bad = c.residual_grew + c.stalled + c.not_finite + c.invalid_params + c.hard_row_broken;
    assert_eq!(bad, 0, "{c:?}");
    assert_eq!(s.bad_statuses, 0, "{s:?}");
    assert!(c.ok > 0, "{c:?}");
    assert!(10 * c.primal_residual < solves, "{c:?}");
    eprintln!("{} {}: {c:?}", s.convexifier, s.planner);
}

#[test]
fn default_scenario_orthogonal_reaches_the_target_safely() {
    for planner in [Planner::None, Planner::Route] {
        let log = check_default_flight(Convexifier::Orthogonal, planner);
        assert_status_counts(&log, 2);
    }
}

#[test]
fn default_scenario_polygon_reaches_the_target_safely() {
    for planner in [Planner::None, Planner::Route] {
        let log = check_default_flight(Convexifier::Polygon, planner);
        assert_status_counts(&log, 1);
    }
}

#[test]
fn control_crate_depends_on_no_generator_solver_or_plotting_crate() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "tree",
            "-p",
            "fastmpc-control",
            "-e",
            "normal",
            "--prefix",
            "none",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8(out.stdout).expect("utf-8");
    let names: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(
        names.contains(&"fastmpc-control"),
        "unexpected output: {tree}"
    );
    for banned in [
        "syn",
        "quote",
        "proc-macro2",
        "clarabel",
        "osqp",
        "plotters",
        "fastmpc-codegen",
        "nalgebra",
    ] {
        assert!(
            !names.contains(&banned),
            "fastmpc-control depends on {banned}:\n{tree}"
        );
    }
}

/// Strictly inside a convex polygon given in either orientation.
fn inside_convex(vertices: &[fastmpc_control::Vec2], p: fastmpc_control::Vec2) -> bool {
    let n = vertices.len();
    let sides: Vec<f64> = (0..n)
        .map(|i| (vertices[(i + 1) % n] - vertices[i]).cross(p - vertices[i]))
        .collect();
    sides.iter().all(|&s| s > 0.0) || sides.iter().all(|&s| s < 0.0)
}

#[test]
fn polygon_scenario_is_flown_without_collision_by_both_convexifiers() {
    let text = include_str!("../../../runtime/scenarios/polygons.toml");
    let scenario = Scenario::parse(text, "runtime/scenarios/polygons.toml")
        .expect("the shipped scenario is valid");
    assert!(scenario.obstacles.iter().any(|o| !o.rectangle));
    for convexifier in [Convexifier::Orthogonal, Convexifier::Polygon] {
        let log = fly(&scenario, &FlightOptions::new(convexifier)).expect("a flight");
        let name = convexifier.name();
        assert!(log.summary.reached, "{name}: {:?}", log.summary);
        assert_eq!(log.summary.collisions, 0, "{name}");
        for p in &log.track {
            for o in &scenario.obstacles {
                assert!(
                    !inside_convex(&o.vertices, *p),
                    "{name}: inside {o:?} at {p:?}"
                );
            }
        }
        let last = *log.track.last().expect("a track");
        assert!(
            (last - scenario.target).norm() <= 0.05,
            "{name}: ended at {last:?}"
        );
    }
}

/// Largest distance between two tracks sampled at the same instants.
fn track_distance(a: &FlightLog, b: &FlightLog) -> f64 {
    assert_eq!(a.track.len(), b.track.len(), "tracks of different length");
    a.track
        .iter()
        .zip(&b.track)
        .map(|(p, q)| (*p - *q).norm())
        .fold(0.0, f64::max)
}

/// Issue 13, defect 1: `--solver reference` was ignored. The flight reports
/// the solver that flew it (from the solver objects in the loop), and the
/// reference flight agrees with the generated one (they solve bit for bit
/// alike, so the closed loops stay together).
#[test]
fn reference_solver_flies_when_asked_and_agrees_with_the_generated_one() {
    use fastmpc::solvers::SolverKind;
    let scenario = Scenario::default_scenario();
    for convexifier in [Convexifier::Orthogonal, Convexifier::Polygon] {
        let mut options = FlightOptions::new(convexifier);
        let generated = fly(&scenario, &options).expect("a flight");
        options.solver = SolverKind::Reference;
        let reference = fly(&scenario, &options).expect("a flight");
        let name = convexifier.name();
        let json = fastmpc::report::json(&[generated.summary.clone(), reference.summary.clone()]);
        let solvers: Vec<&str> = json
            .lines()
            .filter_map(|l| l.trim().strip_prefix("\"solver\": "))
            .collect();
        assert_eq!(
            solvers,
            ["\"generated\",", "\"reference\","],
            "{name}: the solvers named in the JSON:\n{json}"
        );
        let d = track_distance(&generated, &reference);
        assert!(d <= 1e-9, "{name}: tracks differ by {d} m");
        assert!(reference.summary.reached, "{name}: {:?}", reference.summary);
    }
}

fn shipped_scenario(name: &str) -> Scenario {
    let path = format!(
        "{}/../runtime/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Scenario::load(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"))
}

/// Issue 11, field A: the polygon convexifier entered a true obstacle
/// (14 entries, calm air): it slipped into an inflated obstacle in a narrow
/// wedge and its regions, shaped about a centre inside that obstacle, held it
/// there. Checked on the true track, not the flight's count, with and
/// without the planner (the fix is in the convexifier).
#[test]
fn field_a_is_flown_without_collision() {
    let scenario = shipped_scenario("field_a");
    for planner in [Planner::None, Planner::Route] {
        for convexifier in [Convexifier::Orthogonal, Convexifier::Polygon] {
            let options = FlightOptions {
                planner,
                ..FlightOptions::new(convexifier)
            };
            let log = fly(&scenario, &options).expect("a flight");
            let name = format!("{} {}", convexifier.name(), planner.name());
            for p in &log.track {
                for o in &scenario.obstacles {
                    assert!(
                        !inside_convex(&o.vertices, *p),
                        "{name}: inside {o:?} at {p:?}"
                    );
                }
            }
            assert_eq!(log.summary.collisions, 0, "{name}: {:?}", log.summary);
            if planner == Planner::Route {
                assert!(log.summary.reached, "{name}: {:?}", log.summary);
            }
        }
    }
}

/// Issue 11, field B: the orthogonal controller panicked (`f64::clamp` with
/// crossed bounds in `OrthogonalConvexifier::region_after`: the vehicle was
/// inside an inflated obstacle whose nearest side lay outside the arena).
#[test]
fn field_b_is_flown_without_panic_or_collision() {
    let scenario = shipped_scenario("field_b");
    for planner in [Planner::None, Planner::Route] {
        for convexifier in [Convexifier::Orthogonal, Convexifier::Polygon] {
            let options = FlightOptions {
                planner,
                ..FlightOptions::new(convexifier)
            };
            let name = format!("{} {}", convexifier.name(), planner.name());
            let log = std::panic::catch_unwind(|| fly(&scenario, &options).expect("a flight"))
                .unwrap_or_else(|_| panic!("{name}: the flight panicked"));
            assert_eq!(log.summary.collisions, 0, "{name}: {:?}", log.summary);
            assert!(log.summary.reached, "{name}: {:?}", log.summary);
        }
    }
}
