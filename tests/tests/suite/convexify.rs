//! The convexifiers on seeded random obstacle fields, checked geometrically
//! by tests written independently of the constructions: the operating
//! rectangle never overlaps an inflated obstacle, the polygon regions never
//! contain a visible face, and neither allocates.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use fastmpc_control::FaceMap;
use fastmpc_control::geometry::{Rect, Segment, Vec2};
use fastmpc_control::orthogonal::{Expansion, OrthogonalConvexifier, SIDE_ROOM};
use fastmpc_control::polygon::{PolygonConfig, PolygonConvexifier, Quad};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Counts allocations made by the current thread.
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(|a| a.get())
}

const ARENA: Rect = Rect::new(Vec2::new(0.0, 0.0), Vec2::new(5.0, 5.0));
const MARGIN: f64 = 0.125;

fn random_rects(rng: &mut ChaCha8Rng, n: usize) -> Vec<Rect> {
    (0..n)
        .map(|_| {
            let min = Vec2::new(rng.random_range(0.0..4.5), rng.random_range(0.0..4.5));
            let size = Vec2::new(rng.random_range(0.1..1.2), rng.random_range(0.1..1.2));
            Rect::new(min, min + size).inflated(MARGIN)
        })
        .collect()
}

/// A point of the flyable arena outside every obstacle (strictly).
fn free_point(rng: &mut ChaCha8Rng, arena: &Rect, inside: impl Fn(Vec2) -> bool) -> Vec2 {
    loop {
        let p = Vec2::new(
            rng.random_range(arena.min.x..arena.max.x),
            rng.random_range(arena.min.y..arena.max.y),
        );
        if !inside(p) {
            return p;
        }
    }
}

/// Interiors overlap, written out independently of `Rect::interiors_overlap`.
fn overlap_area(a: &Rect, b: &Rect) -> f64 {
    let w = a.max.x.min(b.max.x) - a.min.x.max(b.min.x);
    let h = a.max.y.min(b.max.y) - a.min.y.max(b.min.y);
    if w > 0.0 && h > 0.0 { w * h } else { 0.0 }
}

/// Which side an expansion moves: the one facing a target outside the
/// range, else (with a side room) the nearer one, within `SIDE_ROOM`.
fn moves_up(t: f64, lo: f64, hi: f64) -> bool {
    t > hi || (t >= lo && hi - t < SIDE_ROOM && hi - t <= t - lo)
}

#[test]
fn operating_rectangle_never_overlaps_an_inflated_obstacle() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let arena = ARENA.inflated(-MARGIN);
    // With the side room of flights with the planner (without it, the
    // target inside the range never moves a side).
    let convexifier = OrthogonalConvexifier::new(arena)
        .expect("a valid arena")
        .with_side_room(SIDE_ROOM);
    let mut expanded = 0;
    let mut corners = 0;
    let mut checked = 0;
    for _field in 0..300 {
        let n = rng.random_range(1..10);
        let obstacles = random_rects(&mut rng, n);
        let strictly_inside = |p: Vec2| {
            obstacles
                .iter()
                .any(|o| p.x > o.min.x && p.x < o.max.x && p.y > o.min.y && p.y < o.max.y)
        };
        for _ in 0..10 {
            let position = free_point(&mut rng, &arena, strictly_inside);
            let target = free_point(&mut rng, &arena, strictly_inside);
            let region = convexifier.region(position, target, &obstacles);
            let r = region.rect;
            for (i, o) in obstacles.iter().enumerate() {
                assert!(
                    overlap_area(&r, o) < 1e-12,
                    "rectangle {r:?} overlaps obstacle {i} {o:?} (vehicle {position:?}, target {target:?})"
                );
            }
            // Inside the arena, around the vehicle, setpoint inside and nearest to the target.
            assert!(r.min.x >= arena.min.x && r.max.x <= arena.max.x);
            assert!(r.min.y >= arena.min.y && r.max.y <= arena.max.y);
            assert!(r.min.x <= position.x && position.x <= r.max.x);
            assert!(r.min.y <= position.y && position.y <= r.max.y);
            let s = region.setpoint;
            assert!(r.min.x <= s.x && s.x <= r.max.x && r.min.y <= s.y && s.y <= r.max.y);
            let expected = Vec2::new(
                target.x.clamp(r.min.x, r.max.x),
                target.y.clamp(r.min.y, r.max.y),
            );
            assert_eq!(s, expected);
            // Eq. 2-5, written out: the initial rectangle.
            let mut e = arena;
            for o in &obstacles {
                if o.min.x >= position.x {
                    e.max.x = e.max.x.min(o.min.x);
                }
                if o.max.x <= position.x {
                    e.min.x = e.min.x.max(o.max.x);
                }
                if o.min.y >= position.y {
                    e.max.y = e.max.y.min(o.min.y);
                }
                if o.max.y <= position.y {
                    e.min.y = e.min.y.max(o.max.y);
                }
            }
            assert_eq!(region.initial, e);
            // The expansion moves the side facing the target, outwards; the
            // other axis keeps its sides, or moves out one within
            // `SIDE_ROOM` of a target in its range (a target in a corner).
            let other_axis = |lo: f64, hi: f64, r_lo: f64, r_hi: f64, t: f64| -> bool {
                if (r_lo, r_hi) == (lo, hi) {
                    return false;
                }
                assert!(t >= lo && t <= hi, "{r:?} from {e:?}, target {target:?}");
                assert!(
                    (r_hi > hi && r_lo == lo && hi - t < SIDE_ROOM)
                        || (r_lo < lo && r_hi == hi && t - lo < SIDE_ROOM),
                    "{r:?} from {e:?}, target {target:?}"
                );
                true
            };
            match region.expansion {
                Expansion::None => assert_eq!(r, e),
                Expansion::X => {
                    expanded += 1;
                    if other_axis(e.min.y, e.max.y, r.min.y, r.max.y, target.y) {
                        corners += 1;
                    }
                    assert!(if moves_up(target.x, e.min.x, e.max.x) {
                        r.max.x > e.max.x && r.min.x == e.min.x
                    } else {
                        r.min.x < e.min.x && r.max.x == e.max.x
                    });
                }
                Expansion::Y => {
                    expanded += 1;
                    if other_axis(e.min.x, e.max.x, r.min.x, r.max.x, target.x) {
                        corners += 1;
                    }
                    assert!(if moves_up(target.y, e.min.y, e.max.y) {
                        r.max.y > e.max.y && r.min.y == e.min.y
                    } else {
                        r.min.y < e.min.y && r.max.y == e.max.y
                    });
                }
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 3000);
    assert!(
        expanded > 1000,
        "only {expanded} of {checked} regions were expanded"
    );
    assert!(corners > 0, "no target in a corner among {checked} regions");
}

/// Random convex obstacles: rotated rectangles and triangles, as faces
/// (grouped by obstacle: the ends of each group), then the arena's walls.
fn random_faces(rng: &mut ChaCha8Rng, n: usize) -> (Vec<Vec<Vec2>>, Vec<Segment>, Vec<usize>) {
    let mut polygons = Vec::new();
    for _ in 0..n {
        let c = Vec2::new(rng.random_range(0.3..4.7), rng.random_range(0.3..4.7));
        let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let (cs, sn) = (angle.cos(), angle.sin());
        let local: Vec<Vec2> = if rng.random_bool(0.5) {
            let (w, h) = (rng.random_range(0.1..0.7), rng.random_range(0.1..0.7));
            vec![
                Vec2::new(-w, -h),
                Vec2::new(w, -h),
                Vec2::new(w, h),
                Vec2::new(-w, h),
            ]
        } else {
            let r = rng.random_range(0.15..0.6);
            (0..3)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / 3.0;
                    Vec2::new(r * a.cos(), r * a.sin())
                })
                .collect()
        };
        polygons.push(
            local
                .iter()
                .map(|v| c + v.rotated(cs, sn))
                .collect::<Vec<_>>(),
        );
    }
    let mut faces = Vec::new();
    let mut ends = Vec::new();
    for p in &polygons {
        for i in 0..p.len() {
            faces.push(Segment::new(p[i], p[(i + 1) % p.len()]));
        }
        ends.push(faces.len());
    }
    faces.extend(ARENA.inflated(-MARGIN).sides());
    (polygons, faces, ends)
}

fn inside_convex(polygon: &[Vec2], p: Vec2) -> bool {
    let n = polygon.len();
    (0..n).all(|i| (polygon[(i + 1) % n] - polygon[i]).cross(p - polygon[i]) > 0.0)
}

/// Length of the part of segment `s` strictly inside the convex polygon
/// with anticlockwise `vertices` shrunk by `tol` (Cyrus-Beck clipping
/// against its edge lines, computed from the vertices alone).
fn length_inside(vertices: &[Vec2; 4], s: &Segment, tol: f64) -> f64 {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = s.b - s.a;
    let mut edges = 0;
    for i in 0..4 {
        let (a, b) = (vertices[i], vertices[(i + 1) % 4]);
        let edge = b - a;
        let len = edge.norm();
        if len < 1e-12 {
            continue;
        }
        edges += 1;
        // Inside: cross(edge, p - a) / len >= tol.
        let f0 = edge.cross(s.a - a) / len - tol;
        let fd = edge.cross(d) / len;
        if fd == 0.0 {
            if f0 < 0.0 {
                return 0.0;
            }
        } else {
            let t = -f0 / fd;
            if fd > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if edges < 3 {
        return 0.0; // collapsed: no interior
    }
    ((t1 - t0).max(0.0)) * d.norm()
}

fn check_quad(q: &Quad, sensor: Vec2, faces: &[Segment], radius: f64, what: &str) {
    // Convex and anticlockwise (or collapsed to its centre).
    for i in 0..4 {
        let (a, b, c) = (
            q.vertices[i],
            q.vertices[(i + 1) % 4],
            q.vertices[(i + 2) % 4],
        );
        assert!(
            (b - a).cross(c - b) >= -1e-12,
            "{what}: not convex at vertex {i}: {q:?}"
        );
    }
    // Inside the sensing disc.
    for v in q.vertices {
        assert!(
            (v - sensor).norm() <= radius + 1e-9,
            "{what}: vertex {v:?} outside the sensing disc"
        );
    }
    // No visible face enters it.
    for f in faces {
        if f.distance_to(sensor) <= radius {
            let inside = length_inside(&q.vertices, f, 1e-9);
            assert!(
                inside == 0.0,
                "{what}: visible face {f:?} enters the region by {inside} m: {q:?}"
            );
        }
    }
}

#[test]
fn polygon_regions_never_contain_a_visible_face() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let config = PolygonConfig::default();
    let radius = config.sensing_radius;
    let arena = ARENA.inflated(-MARGIN);
    let mut tight = 0;
    let mut stages = 0;
    for field in 0..150 {
        let n = rng.random_range(2..9);
        let (polygons, faces, ends) = random_faces(&mut rng, n);
        let map = FaceMap::new(&faces, &ends, arena).expect("a valid map");
        let blocked = |p: Vec2| polygons.iter().any(|poly| inside_convex(poly, p));
        let mut convexifier = PolygonConvexifier::new(config).expect("a valid shape");
        for trial in 0..6 {
            let position = free_point(&mut rng, &arena, blocked);
            let target = free_point(&mut rng, &arena, blocked);
            // A previous plan: a wobbly walk from the vehicle.
            let mut plan = [position; 20];
            let mut p = position;
            let step = Vec2::new(rng.random_range(-0.04..0.04), rng.random_range(-0.04..0.04));
            for slot in plan.iter_mut() {
                p = p
                    + step
                    + Vec2::new(rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01));
                *slot = p;
            }
            let previous = if trial % 2 == 0 { Some(&plan) } else { None };
            let regions = convexifier.regions::<20>(position, target, previous, &map);
            for (k, q) in regions.stages.iter().enumerate() {
                let what = format!("field {field} trial {trial} stage {}", k + 1);
                check_quad(q, position, &faces, radius, &what);
                stages += 1;
                // Shrunk no more than needed: 0.1 % larger, it breaks a rule.
                if q.scale < 1.0 && q.scale > 1e-6 {
                    let mut grown = q.vertices;
                    for v in grown.iter_mut() {
                        *v = q.centre + (*v - q.centre) * 1.001;
                    }
                    let leaves_disc = grown.iter().any(|v| (*v - position).norm() > radius);
                    let hit = faces
                        .iter()
                        .filter(|f| f.distance_to(position) <= radius)
                        .any(|f| length_inside(&grown, f, 0.0) > 0.0);
                    assert!(leaves_disc || hit, "{what}: shrunk more than needed: {q:?}");
                    tight += 1;
                }
            }
            // Stage 1 is about the vehicle, and holds the setpoint.
            let first = &regions.stages[0];
            assert_eq!(first.centre, position);
            assert!(first.contains(regions.setpoint, 1e-9));
            if first.contains(target, 0.0) {
                assert_eq!(regions.setpoint, target);
            }
        }
    }
    assert_eq!(stages, 150 * 6 * 20);
    assert!(
        tight > 1000,
        "only {tight} shrunk regions were checked for tightness"
    );
}

#[test]
fn convexifiers_do_not_allocate() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let rects = random_rects(&mut rng, 8);
    let (_, faces, ends) = random_faces(&mut rng, 8);
    let map = FaceMap::new(&faces, &ends, ARENA.inflated(-MARGIN)).expect("a valid map");
    let orthogonal = OrthogonalConvexifier::new(ARENA.inflated(-MARGIN)).expect("a valid arena");
    let mut polygon = PolygonConvexifier::new(PolygonConfig::default()).expect("a valid shape");
    let plan = [Vec2::new(2.0, 2.0); 20];
    let before = allocations();
    let r = orthogonal.region(Vec2::new(0.3, 0.3), Vec2::new(4.5, 4.5), &rects);
    let q = polygon.regions::<20>(Vec2::new(2.0, 2.0), Vec2::new(4.5, 4.5), Some(&plan), &map);
    let after = allocations();
    assert_eq!(after - before, 0);
    // The work was done (keeps the calls from being optimised away).
    assert!(r.rect.max.x > r.rect.min.x && q.stages[0].scale >= 0.0);
}

#[test]
fn control_steps_and_the_route_planner_do_not_allocate() {
    use fastmpc_control::controller::{ControllerConfig, OrthogonalController, PolygonController};
    use fastmpc_control::estimator::AxisEstimate;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    use fastmpc_control::route::{RouteConfig, RoutePlanner};
    let rects = random_rects(&mut rng, 6);
    let (_, faces, ends) = random_faces(&mut rng, 6);
    let arena = ARENA.inflated(-MARGIN);
    let map = FaceMap::new(&faces, &ends, arena).expect("a valid map");
    let generated = fastmpc::solvers::SolverChoice::GENERATED;
    let mut orthogonal = OrthogonalController::new(
        [
            generated.axis().expect("a solver"),
            generated.axis().expect("a solver"),
        ],
        arena,
        ControllerConfig::default(),
    )
    .expect("a valid controller");
    let mut polygon = PolygonController::new(
        generated.planar().expect("a solver"),
        PolygonConfig::default(),
        ControllerConfig::default(),
    )
    .expect("a valid controller");
    let mut planner = RoutePlanner::new(RouteConfig::default()).expect("a valid planner");
    let target = Vec2::new(4.6, 4.6);
    let mut moved = 0.0;
    let before = allocations();
    for k in 0..40 {
        let e = |p: f64| AxisEstimate { p, v: 0.1, a: 0.0 };
        let p = 0.3 + 0.01 * k as f64;
        let carrot = planner.carrot(Vec2::new(p, p), target, &map);
        let a = orthogonal.step([e(p), e(p)], carrot.point, &rects);
        let (b, _) = polygon.step([e(p), e(p)], carrot.point, &map);
        moved += a.u.x.abs() + b.u.y.abs();
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "allocations in 80 control steps and 40 planner steps"
    );
    assert!(
        planner.plans() >= 2,
        "the planner planned {} times",
        planner.plans()
    );
    assert!(moved > 0.0, "the controllers commanded something");
}
