//! Issue 11, item 1: `fastmpc-control` never panics. Both controllers (with
//! the generated solvers) and the route planner are driven for 100 000
//! steps each from random states: anywhere in or out of the arena, inside
//! obstacles, huge velocities, NaN and infinite measurements and targets,
//! among degenerate obstacles (slivers, touching, overlapping, zero-width,
//! crossed, sharp, wrongly oriented). Every step must return a finite input,
//! brake exactly when its input was not finite, and count it.

use fastmpc::solvers::SolverChoice;
use fastmpc_control::controller::{ControllerConfig, OrthogonalController, PolygonController};
use fastmpc_control::estimator::{AxisEstimate, AxisKalman, EstimatorConfig};
use fastmpc_control::polygon::PolygonConfig;
use fastmpc_control::route::{RouteConfig, RoutePlanner};
use fastmpc_control::vehicle::AxisDynamics;
use fastmpc_control::{FaceMap, Rect, Segment, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STEPS: usize = 100_000;
/// Steps between new obstacle fields (and a controller reset now and then).
const FIELD_STEPS: usize = 250;

fn arena() -> Rect {
    Rect::new(Vec2::new(0.125, 0.125), Vec2::new(6.875, 5.875))
}

/// A number that is now and then not finite or absurdly large.
fn wild(rng: &mut ChaCha8Rng, typical: f64) -> f64 {
    match rng.random_range(0..200) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3..=8 => {
            let e = rng.random_range(3.0..300.0);
            if rng.random_bool(0.5) {
                10f64.powf(e)
            } else {
                -10f64.powf(e)
            }
        }
        _ => rng.random_range(-typical..typical),
    }
}

/// A position: mostly in or near the arena, sometimes wild.
fn position(rng: &mut ChaCha8Rng) -> Vec2 {
    if rng.random_bool(0.9) {
        Vec2::new(rng.random_range(-1.0..8.0), rng.random_range(-1.0..7.0))
    } else {
        Vec2::new(wild(rng, 20.0), wild(rng, 20.0))
    }
}

fn estimate(rng: &mut ChaCha8Rng, p: f64) -> AxisEstimate {
    let v = if rng.random_bool(0.95) {
        rng.random_range(-1.0..1.0)
    } else {
        wild(rng, 1e3)
    };
    let a = if rng.random_bool(0.95) {
        rng.random_range(-3.0..3.0)
    } else {
        wild(rng, 1e3)
    };
    AxisEstimate { p, v, a }
}

fn finite(e: &[AxisEstimate; 2], target: Vec2) -> bool {
    e.iter()
        .all(|e| e.p.is_finite() && e.v.is_finite() && e.a.is_finite())
        && target.is_finite()
}

/// Axis-aligned obstacles of every degenerate kind.
fn rects(rng: &mut ChaCha8Rng) -> Vec<Rect> {
    let mut out: Vec<Rect> = Vec::new();
    for _ in 0..rng.random_range(0..12) {
        let min = Vec2::new(rng.random_range(-0.5..7.0), rng.random_range(-0.5..6.0));
        let size = Vec2::new(rng.random_range(0.0..1.5), rng.random_range(0.0..1.5));
        let r = match rng.random_range(0..8) {
            0 => Rect::new(min, min + Vec2::new(1e-9, size.y)), // sliver
            1 => Rect::new(min, Vec2::new(min.x, min.y + size.y)), // zero width
            2 => Rect::new(min, min),                           // a point
            3 => Rect::new(min + size, min),                    // crossed
            4 => match out.last() {
                // touching the previous one
                Some(p) => Rect::new(Vec2::new(p.max.x, p.min.y), p.max + size),
                None => Rect::new(min, min + size),
            },
            5 => match out.last() {
                // overlapping the previous one
                Some(p) => Rect::new(p.min + size * 0.3, p.max + size),
                None => Rect::new(min, min + size),
            },
            6 => Rect::new(Vec2::new(-1.0, min.y), Vec2::new(8.0, min.y + 0.3)), // a wall across
            _ => Rect::new(min, min + size),
        };
        out.push(r.inflated(0.125));
    }
    out
}

/// Convex-ish polygons of every degenerate kind, as grouped faces.
fn polygons(rng: &mut ChaCha8Rng) -> (Vec<Segment>, Vec<usize>) {
    let mut faces = Vec::new();
    let mut ends = Vec::new();
    for _ in 0..rng.random_range(0..8) {
        let c = Vec2::new(rng.random_range(0.0..7.0), rng.random_range(0.0..6.0));
        let r = rng.random_range(0.0..1.0);
        let vertices: Vec<Vec2> = match rng.random_range(0..7) {
            // a sliver triangle
            0 => vec![c, c + Vec2::new(r, 1e-7), c + Vec2::new(r, 2e-7)],
            // all on one line (zero width)
            1 => vec![c, c + Vec2::new(r, r), c + Vec2::new(2.0 * r, 2.0 * r)],
            // a repeated vertex
            2 => vec![c, c, c + Vec2::new(r, 0.0), c + Vec2::new(0.0, r)],
            // clockwise
            3 => vec![c, c + Vec2::new(0.0, r), c + Vec2::new(r, 0.0)],
            // a sharp spike
            4 => vec![c, c + Vec2::new(3.0 * r, 0.01), c + Vec2::new(0.0, 0.02)],
            // a single point
            5 => vec![c],
            _ => {
                let n = rng.random_range(3..9);
                (0..n)
                    .map(|i| {
                        let a = i as f64 * std::f64::consts::TAU / n as f64;
                        c + Vec2::new(r * a.cos(), 0.5 * r * a.sin())
                    })
                    .collect()
            }
        };
        for i in 0..vertices.len() {
            faces.push(Segment::new(
                vertices[i],
                vertices[(i + 1) % vertices.len()],
            ));
        }
        ends.push(faces.len());
    }
    faces.extend(arena().sides());
    (faces, ends)
}

#[test]
fn orthogonal_controller_and_planner_survive_anything() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let solvers = SolverChoice::GENERATED;
    let mut controller = OrthogonalController::new(
        [
            solvers.axis().expect("a solver"),
            solvers.axis().expect("a solver"),
        ],
        arena(),
        ControllerConfig::default(),
    )
    .expect("a valid controller");
    let mut planner = RoutePlanner::new(RouteConfig::default()).expect("a valid planner");
    let (mut obstacles, mut faces, mut ends) = (Vec::new(), Vec::new(), Vec::new());
    let mut broken_field = false;
    let mut expected_brakes = 0u32;
    let mut solved = 0u32;
    for step in 0..STEPS {
        if step % FIELD_STEPS == 0 {
            obstacles = rects(&mut rng);
            // Now and then an obstacle that is not finite: every step brakes.
            broken_field = rng.random_bool(0.05);
            if broken_field {
                obstacles.push(Rect::new(Vec2::new(f64::NAN, 1.0), Vec2::new(2.0, 2.0)));
            }
            (faces, ends) = polygons(&mut rng);
            if rng.random_bool(0.3) {
                controller.reset();
                planner.reset();
            }
        }
        let p = position(&mut rng);
        let e = [estimate(&mut rng, p.x), estimate(&mut rng, p.y)];
        let target = position(&mut rng);
        let map = FaceMap::new(&faces, &ends, arena()).expect("finite faces");
        let carrot = planner.carrot(p, target, &map);
        let moderate = |v: Vec2| v.is_finite() && v.x.abs() < 1e6 && v.y.abs() < 1e6;
        if moderate(p) && moderate(target) {
            assert!(carrot.point.is_finite(), "step {step}: carrot {carrot:?}");
        }
        let report = controller.step(e, target, &obstacles);
        let brake = broken_field || !finite(&e, target);
        expected_brakes += u32::from(brake);
        assert_eq!(report.braked, brake, "step {step}: {e:?} {target:?}");
        assert!(report.u.is_finite(), "step {step}: u = {:?}", report.u);
        if brake {
            assert_eq!(report.u, Vec2::ZERO);
        } else {
            solved += report.solves;
        }
    }
    assert_eq!(controller.braked_steps(), expected_brakes);
    assert!(
        expected_brakes > 1000 && solved > 100_000,
        "the fuzz did too little: {expected_brakes} brakes, {solved} solves"
    );
}

#[test]
fn polygon_controller_survives_anything() {
    let mut rng = ChaCha8Rng::seed_from_u64(2027);
    let solver = SolverChoice::GENERATED.planar().expect("a solver");
    let mut controller = PolygonController::new(
        solver,
        PolygonConfig::default(),
        ControllerConfig::default(),
    )
    .expect("a valid controller");
    let (mut faces, mut ends) = (Vec::new(), Vec::new());
    let mut expected_brakes = 0u32;
    let mut regions = 0u32;
    for step in 0..STEPS {
        if step % FIELD_STEPS == 0 {
            (faces, ends) = polygons(&mut rng);
            if rng.random_bool(0.3) {
                controller.reset();
            }
        }
        let map = FaceMap::new(&faces, &ends, arena()).expect("finite faces");
        let p = position(&mut rng);
        let e = [estimate(&mut rng, p.x), estimate(&mut rng, p.y)];
        let target = position(&mut rng);
        let (report, stages) = controller.step(e, target, &map);
        let brake = !finite(&e, target);
        expected_brakes += u32::from(brake);
        assert_eq!(report.braked, brake, "step {step}");
        assert_eq!(stages.is_none(), brake, "step {step}");
        assert!(report.u.is_finite(), "step {step}: u = {:?}", report.u);
        regions += u32::from(stages.is_some());
    }
    assert_eq!(controller.braked_steps(), expected_brakes);
    assert!(
        expected_brakes > 500 && regions > 90_000,
        "the fuzz did too little: {expected_brakes} brakes, {regions} regions"
    );
}

#[test]
fn maps_with_numbers_that_are_not_finite_are_refused() {
    let good = [Segment::new(Vec2::new(1.0, 1.0), Vec2::new(2.0, 1.0))];
    assert!(FaceMap::new(&good, &[1], arena()).is_ok());
    let bad = [Segment::new(Vec2::new(1.0, f64::NAN), Vec2::new(2.0, 1.0))];
    assert!(FaceMap::new(&bad, &[1], arena()).is_err());
    assert!(
        FaceMap::new(&good, &[2], arena()).is_err(),
        "an end past the faces"
    );
    let inverted = Rect::new(Vec2::new(1.0, 1.0), Vec2::new(0.0, 2.0));
    assert!(FaceMap::new(&good, &[1], inverted).is_err());
}

#[test]
fn the_estimator_skips_fixes_that_are_not_finite() {
    let mut rng = ChaCha8Rng::seed_from_u64(2028);
    let mut filter = AxisKalman::new(&AxisDynamics::AR_DRONE, &EstimatorConfig::default())
        .expect("a valid filter");
    let mut skipped = 0;
    let mut recovered = 0;
    let mut last_bad = false;
    for _ in 0..20_000 {
        let z = wild(&mut rng, 5.0);
        let u = wild(&mut rng, 0.37);
        let e = filter.update(z, u);
        skipped += u32::from(!z.is_finite());
        let sane = e.p.is_finite() && e.v.is_finite() && e.a.is_finite();
        if last_bad && z.is_finite() && z.abs() < 10.0 && sane {
            recovered += 1;
        }
        last_bad = !sane || !z.is_finite();
    }
    assert_eq!(filter.skipped_fixes(), skipped);
    assert!(
        skipped > 100 && recovered > 10,
        "{skipped} skipped, {recovered} recovered"
    );
}
