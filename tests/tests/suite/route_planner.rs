//! The route planner and the random fields of `sweep`, against references
//! written here: the planner's shortest route equals Dijkstra's on a
//! visibility graph of the obstacles' own vertices (edges clipped against
//! each polygon, not through the planner's intersection test), fields are
//! deterministic and solvable, and a sweep of 100 fields (50 calm, 50
//! disturbed) arrives without a collision or a panic. Dense fields (issue
//! 21): passages the planner must find or refuse, a field that needed the
//! planner to back out of a stall, the worst-case work of a step, and
//! shards of a sweep merged into one run.

use fastmpc::fields::{self, Density};
use fastmpc::flight::{self, Convexifier, Planner};
use fastmpc::scenario::Scenario;
use fastmpc::sweep::{self, Shard, SweepOptions, SweepResult};
use fastmpc_control::route::{self, MAX_FACES, RouteConfig, RoutePlanner, RouteStatus};
use fastmpc_control::{FaceMap, Rect, Segment, Vec2};

/// Length of the part of segment `a b` strictly inside the convex polygon
/// (anticlockwise `poly`), by clipping against its edge lines.
fn length_inside(poly: &[Vec2], a: Vec2, b: Vec2) -> f64 {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = b - a;
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let e = q - p;
        // Inside: cross(e, x - p) > 0.
        let f0 = e.cross(a - p);
        let fd = e.cross(d);
        if fd == 0.0 {
            if f0 <= 0.0 {
                return 0.0;
            }
        } else if fd > 0.0 {
            t0 = t0.max(-f0 / fd);
        } else {
            t1 = t1.min(-f0 / fd);
        }
    }
    (t1 - t0).max(0.0) * d.norm()
}

/// Dijkstra over start, target and every inflated vertex in the flyable
/// arena; an edge may touch obstacles but not cross one's interior.
fn reference_shortest_path(scenario: &Scenario) -> f64 {
    let obstacles = scenario.inflated_obstacles();
    let arena = scenario.flyable_arena();
    let mut nodes = vec![scenario.start, scenario.target];
    for o in &obstacles {
        nodes.extend(o.vertices.iter().copied().filter(|v| {
            v.x >= arena.min.x && v.x <= arena.max.x && v.y >= arena.min.y && v.y <= arena.max.y
        }));
    }
    let free = |a: Vec2, b: Vec2| {
        obstacles
            .iter()
            .all(|o| length_inside(&o.vertices, a, b) <= 1e-9)
    };
    let n = nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    loop {
        let Some(u) = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&i, &j| dist[i].total_cmp(&dist[j]))
        else {
            return f64::INFINITY;
        };
        if u == 1 {
            return dist[1];
        }
        done[u] = true;
        for v in 0..n {
            if !done[v] && free(nodes[u], nodes[v]) {
                let d = dist[u] + (nodes[v] - nodes[u]).norm();
                if d < dist[v] {
                    dist[v] = d;
                }
            }
        }
    }
}

#[test]
fn the_planner_finds_the_shortest_route_around_known_obstacles() {
    let mut detours = 0;
    for index in 0..40 {
        let field = fields::field(7, index, false).expect("a field");
        let s = &field.scenario;
        let expected = reference_shortest_path(s);
        let straight = (s.target - s.start).norm();
        assert!(
            (field.shortest_path_m - expected).abs() <= 1e-4,
            "field {index}: planner {} m, reference {expected} m",
            field.shortest_path_m
        );
        assert!(field.shortest_path_m >= straight - 1e-9);
        if field.shortest_path_m > straight + 0.01 {
            detours += 1;
        }
    }
    assert!(detours >= 10, "only {detours} of 40 fields need a detour");
}

#[test]
fn an_unknown_map_is_free_until_sensed() {
    let field = fields::field(7, 0, false).expect("a field");
    let s = &field.scenario;
    let map = s.polygon_map();
    let view = map.view().expect("a valid map");
    // Sensing nothing (a radius far below any obstacle's distance) the
    // route is the straight line, whatever is in the way.
    let mut blind = RoutePlanner::new(RouteConfig {
        sensing_radius: 1e-6,
        ..RouteConfig::default()
    })
    .expect("a planner");
    let carrot = blind.carrot(s.start, s.target, &view);
    assert_eq!(blind.status(), RouteStatus::Direct);
    // The farthest seen point of the one leg (to the bisection's 2^-16).
    assert!(
        (carrot.point - s.target).norm() <= 1e-4 * (s.target - s.start).norm(),
        "{carrot:?}"
    );
    // Knowing the map, it is the shortest route, which here is not straight.
    let mut known = RoutePlanner::new(RouteConfig {
        known_map: true,
        ..RouteConfig::default()
    })
    .expect("a planner");
    known.carrot(s.start, s.target, &view);
    assert_eq!(known.status(), RouteStatus::Route);
    assert!(known.route().len() > 2);
}

/// A face in view shows its whole obstacle: the far faces too (so the
/// route can turn round the far corners), not the obstacles out of view.
#[test]
fn an_obstacle_is_known_whole_once_a_face_is_in_view() {
    let toml = r#"
name = "one_in_view"
duration_s = 10.0
start = [1.0, 2.0]
target = [5.0, 2.0]
sensing_radius_m = 1.0
margin_m = 0.125
velocity_limit_mps = 0.5
[arena]
min = [0.0, 0.0]
max = [6.0, 4.0]
[[rectangles]]
min = [2.0, 1.0]
max = [4.0, 3.0]
[[rectangles]]
min = [5.2, 3.2]
max = [5.6, 3.6]
"#;
    let s = Scenario::parse(toml, "one_in_view").expect("a valid scenario");
    let map = s.polygon_map();
    let view = map.view().expect("a valid map");
    let mut planner = RoutePlanner::new(RouteConfig {
        sensing_radius: s.sensing_radius_m,
        ..RouteConfig::default()
    })
    .expect("a planner");
    // The near face is 0.875 m away, the far one 3.125 m, the other
    // obstacle about 4 m.
    planner.carrot(s.start, s.target, &view);
    assert!((0..4).all(|f| planner.knows(f)));
    assert!((4..8).all(|f| !planner.knows(f)));
    // Round the obstacle (inflated: x 1.875..4.125, y 0.875..3.125), over
    // or under it, by a node of its far face (0.15 m out), which knowing
    // only the near face would not give.
    assert_eq!(planner.status(), RouteStatus::Route);
    let route = planner.route();
    assert!(route.len() >= 4, "{route:?}");
    assert!(route.iter().any(|p| p.x > 4.2), "{route:?}");
    // Longer than over the top with the corners only: 2 * 1.125 up and
    // down plus 2.25 along.
    assert!(planner.route_length() > 2.0 * 1.125f64.hypot(0.875) + 2.25);
}

/// Disturbed fields of seed 2027 that did not arrive with the planner
/// before (issue 11's disturbed sweep): 18, the planner found no route
/// past half-seen obstacles and the vehicle headed straight for the target
/// into a pocket (both convexifiers); 596 (orthogonal), the same round a
/// cluster whose far side was out of view; 825 (orthogonal), the target
/// 2 cm from two sides of the rectangle, one moved out, the other's
/// barrier held the vehicle 6 cm short.
#[test]
fn previously_failing_disturbed_fields_arrive() {
    let flights = [
        (18, Convexifier::Orthogonal),
        (18, Convexifier::Polygon),
        (596, Convexifier::Orthogonal),
        (825, Convexifier::Orthogonal),
    ];
    for (index, convexifier) in flights {
        let field = fields::field(2027, index, true).expect("a field");
        let options = sweep::flight_options(convexifier, Planner::Route);
        let log = flight::fly(&field.scenario, &options).expect("a flight");
        let s = &log.summary;
        let name = format!("field {index} {}", convexifier.name());
        assert!(s.reached, "{name}: {s:?}");
        assert_eq!(s.collisions, 0, "{name}: {s:?}");
        // The cause in 18 and 596: no route found where there was one.
        let lost = log
            .samples
            .iter()
            .filter(|x| x.route == Some(RouteStatus::NoRoute));
        assert_eq!(lost.count(), 0, "{name}");
        let ratio = s.time_to_target_s.expect("reached") / field.lower_bound_s;
        assert!(ratio < 2.0, "{name}: time ratio {ratio}");
    }
}

#[test]
fn random_fields_are_deterministic_and_solvable() {
    for index in [0, 5, 17] {
        for disturbed in [false, true] {
            let a = fields::field(3, index, disturbed).expect("a field");
            let b = fields::field(3, index, disturbed).expect("a field");
            assert_eq!(a.toml, b.toml);
            assert!(fields::solvable(&a.scenario, Density::Sparse));
            let reparsed = Scenario::parse(&a.toml, "field").expect("a valid scenario");
            assert_eq!(reparsed, a.scenario);
            let d = a.scenario.disturbance;
            assert_eq!(d.wind.norm() > 0.0 || d.gain_error != 0.0, disturbed);
            assert!(d.wind.norm() <= 0.05 + 1e-3 && d.acceleration.norm() <= 0.1 + 1e-3);
            assert!(d.gain_error.abs() <= 0.1);
        }
    }
    let other = fields::field(4, 0, false).expect("a field");
    assert_ne!(
        other.toml,
        fields::field(3, 0, false).expect("a field").toml
    );
}

/// CI's sweep (issue 11): 100 fields, both convexifiers, with the planner.
#[test]
fn a_sweep_of_100_fields_arrives_without_collision_or_panic() {
    for (seed, disturbed) in [(101, false), (102, true)] {
        let options = SweepOptions {
            fields: 50,
            seed,
            disturbed,
            density: Density::Sparse,
            shard: None,
            convexifiers: vec![Convexifier::Orthogonal, Convexifier::Polygon],
            planners: vec![Planner::Route],
        };
        let fields = sweep::make_fields(&options).expect("fields");
        let result = sweep::run(&options, &fields, &|| {});
        println!("{}", sweep::table(&result));
        assert_eq!(result.flights.len(), 100);
        for row in &result.rows {
            let name = format!("{} {} disturbed {disturbed}", row.convexifier, row.planner);
            assert_eq!(row.flights, 50, "{name}");
            assert_eq!(row.panics + row.failed_to_start, 0, "{name}: {row:?}");
            assert_eq!(row.collisions, 0, "{name}: {row:?}");
            // The 1000-field sweeps (docs/measurements.md) reach 99.5 % or more;
            // these 50 all arrive today, one miss is let pass.
            assert!(row.reached >= 49, "{name}: {row:?}");
            let median = row.median_time_ratio.expect("reached flights");
            assert!(median < 1.5, "{name}: median time ratio {median}");
        }
    }
}

/// Dense fields: deterministic, solvable at the margin + 8 cm, as cluttered
/// as issue 21 describes, and apart from the sparse fields of the seed.
#[test]
fn dense_fields_are_deterministic_solvable_and_cluttered() {
    for index in 0..12 {
        let a = fields::field_of(9, index, false, Density::Dense).expect("a field");
        let b = fields::field_of(9, index, false, Density::Dense).expect("a field");
        assert_eq!(a.toml, b.toml);
        let s = &a.scenario;
        assert!(fields::solvable(s, Density::Dense), "field {index}");
        let rectangles = a.toml.matches("[[rectangles]]").count();
        let polygons = a.toml.matches("[[polygons]]").count();
        assert!(
            (10..=18).contains(&rectangles),
            "field {index}: {rectangles}"
        );
        assert!((2..=5).contains(&polygons), "field {index}: {polygons}");
        assert_eq!(s.obstacles.len(), rectangles + polygons);
        let size = s.arena.max - s.arena.min;
        assert!((5.0..=8.0).contains(&size.x) && (5.0..=6.0).contains(&size.y));
        assert!((s.target - s.start).norm() >= 0.5 * size.x.hypot(size.y));
        assert!(a.shortest_path_m.is_finite() && a.shortest_path_m >= (s.target - s.start).norm());
        let sparse = fields::field_of(9, index, false, Density::Sparse).expect("a field");
        assert_ne!(a.toml, sparse.toml);
    }
}

/// The map of grown `rects` (already inflated) in `arena`.
fn faces_of(rects: &[Rect]) -> (Vec<Segment>, Vec<usize>) {
    let mut faces = Vec::new();
    let mut ends = Vec::new();
    for r in rects {
        faces.extend(r.sides());
        ends.push(faces.len());
    }
    (faces, ends)
}

fn with_walls(mut faces: Vec<Segment>, arena: Rect) -> Vec<Segment> {
    faces.extend(arena.sides().iter().map(|s| Segment::new(s.b, s.a)));
    faces
}

/// A wall across the arena (x = 2 .. 2.4) with one gap of `gap` m between
/// its two (already grown) halves at y = 2; the route from (1, 2) to
/// (3.4, 2) and its status.
fn through_gap(gap: f64) -> (RouteStatus, f64, Vec<Vec2>) {
    let arena = Rect::new(Vec2::new(0.0, 0.0), Vec2::new(4.4, 4.0));
    let rects = [
        Rect::new(Vec2::new(2.0, -1.0), Vec2::new(2.4, 2.0 - 0.5 * gap)),
        Rect::new(Vec2::new(2.0, 2.0 + 0.5 * gap), Vec2::new(2.4, 5.0)),
    ];
    let (faces, ends) = faces_of(&rects);
    let faces = with_walls(faces, arena);
    let map = FaceMap::new(&faces, &ends, arena).expect("a map");
    let mut planner = RoutePlanner::new(RouteConfig {
        known_map: true,
        ..RouteConfig::default()
    })
    .expect("a planner");
    let length = planner.plan(Vec2::new(1.0, 2.0), Vec2::new(3.4, 2.0), &map);
    (planner.status(), length, planner.route().to_vec())
}

/// Issue 21, item 1: a passage between grown obstacles is found down to
/// twice the narrow clearance (the wide search alone closed those below
/// twice the edge clearance, 20 cm, which dense fields have), and one
/// narrower is no passage: the planner says so (no route) instead of
/// sending the vehicle into it.
#[test]
fn narrow_passages_are_found_and_closed_ones_refused() {
    let config = RouteConfig::default();
    // 16 cm: the narrowest passage of a dense field (margin + 8 cm on both
    // sides of the grid's path).
    let (status, length, route) = through_gap(0.16);
    assert_ne!(status, RouteStatus::NoRoute, "{route:?}");
    // Straight through the gap, give or take the nodes 5 cm off its line.
    assert!(length < 2.4 + 0.05, "{length} {route:?}");
    assert!(
        route.iter().all(|p| (p.y - 2.0).abs() <= 0.08 + 1e-9),
        "{route:?}"
    );
    // Wide: straight through.
    let (status, length, _) = through_gap(0.6);
    assert_eq!(status, RouteStatus::Direct);
    assert!((length - 2.4).abs() < 1e-9);
    // Just under twice the narrow clearance, and a gap that the grown
    // obstacles close (they overlap): no route, the arena being spanned.
    for gap in [2.0 * config.narrow_clearance - 0.005, -0.05] {
        let (status, length, route) = through_gap(gap);
        assert_eq!(status, RouteStatus::NoRoute, "gap {gap}: {route:?}");
        assert!(length.is_infinite());
    }
}

/// Issue 21's field 25: both convexifiers nosed into a pocket or a gap
/// narrower than the margin allows, stalled there and never backed out to
/// the passage that exists (17-21 stalls, 111-114 plans in 90 s).
#[test]
fn the_dense_field_that_stalled_both_convexifiers_is_reached() {
    let text = include_str!("../../../runtime/scenarios/dense_field025.toml");
    let scenario =
        Scenario::parse(text, "runtime/scenarios/dense_field025.toml").expect("a valid scenario");
    for convexifier in [Convexifier::Orthogonal, Convexifier::Polygon] {
        let options = sweep::flight_options(convexifier, Planner::Route);
        let log = flight::fly(&scenario, &options).expect("a flight");
        let s = &log.summary;
        assert!(s.reached, "{}: {s:?}", convexifier.name());
        assert_eq!(s.collisions, 0, "{}: {s:?}", convexifier.name());
        assert!(
            s.stalls <= route::MAX_ESCAPES,
            "{}: {s:?}",
            convexifier.name()
        );
    }
}

/// The planner's worst case per step (module doc of `route`, "Work") at
/// the largest map it plans over: 256 obstacle faces, all known, and a
/// target walled in, so every search expands every node and fails.
#[test]
fn the_work_of_a_step_is_within_its_stated_bound_at_the_largest_map() {
    let arena = Rect::new(Vec2::new(0.0, 0.0), Vec2::new(12.0, 12.0));
    let mut rects = Vec::new();
    // The target (11, 11) in a closed box of four overlapping bars.
    let (lo, hi) = (10.4, 11.6);
    rects.push(Rect::new(
        Vec2::new(lo - 0.2, lo - 0.2),
        Vec2::new(hi + 0.2, lo),
    ));
    rects.push(Rect::new(
        Vec2::new(lo - 0.2, hi),
        Vec2::new(hi + 0.2, hi + 0.2),
    ));
    rects.push(Rect::new(
        Vec2::new(lo - 0.2, lo - 0.2),
        Vec2::new(lo, hi + 0.2),
    ));
    rects.push(Rect::new(
        Vec2::new(hi, lo - 0.2),
        Vec2::new(hi + 0.2, hi + 0.2),
    ));
    // 60 small squares on a grid elsewhere.
    'grid: for i in 0..8 {
        for j in 0..8 {
            if rects.len() == MAX_FACES / 4 {
                break 'grid;
            }
            let c = Vec2::new(1.0 + 1.2 * i as f64, 1.0 + 1.2 * j as f64);
            if c.x > 9.5 && c.y > 9.5 {
                continue;
            }
            rects.push(Rect::new(c - Vec2::new(0.2, 0.2), c + Vec2::new(0.2, 0.2)));
        }
    }
    let (faces, ends) = faces_of(&rects);
    assert_eq!(faces.len(), MAX_FACES);
    let faces = with_walls(faces, arena);
    let map = FaceMap::new(&faces, &ends, arena).expect("a map");
    let mut planner = RoutePlanner::new(RouteConfig {
        known_map: true,
        ..RouteConfig::default()
    })
    .expect("a planner");
    let carrot = planner.carrot(Vec2::new(0.3, 0.3), Vec2::new(11.0, 11.0), &map);
    assert_eq!(carrot.status, RouteStatus::NoRoute);
    // Holds instead of heading into the box.
    assert_eq!(carrot.point, Vec2::new(0.3, 0.3));
    let work = planner.last_step_work();
    let bound = route::worst_step_work(&map);
    assert!(work <= bound, "{work} > {bound}");
    println!("work {work} of at most {bound}");
    // Both searches ran to the end: at least every node's edges to the
    // start's neighbours (4.2e7 here, of the bound's 6.2e8, since A* tests
    // an edge only to a node it would reach more cheaply).
    assert!(work >= bound / 20, "{work} of {bound}");
    // One more face and the map is not planned over.
    let mut more = rects.clone();
    more.push(Rect::new(Vec2::new(0.6, 11.0), Vec2::new(0.7, 11.1)));
    let (faces, ends) = faces_of(&more);
    let faces = with_walls(faces, arena);
    let map = FaceMap::new(&faces, &ends, arena).expect("a map");
    let carrot = planner.carrot(Vec2::new(0.3, 0.3), Vec2::new(11.0, 11.0), &map);
    assert_eq!(carrot.status, RouteStatus::OverCapacity);
}

/// The result without its solve times (which differ from run to run).
fn untimed(mut result: SweepResult) -> SweepResult {
    for f in &mut result.flights {
        if let sweep::Outcome::Flown(s) = &mut f.outcome {
            s.solve_us_mean = 0.0;
            s.solve_us_peak = 0.0;
        }
    }
    result
}

/// Issue 21, item 5: three shards of a dense sweep, each written to JSON
/// and read back, merge into exactly the result of one run.
#[test]
fn three_shards_merged_equal_one_run() {
    let options = SweepOptions {
        fields: 5,
        seed: 21,
        disturbed: true,
        density: Density::Dense,
        shard: None,
        convexifiers: vec![Convexifier::Orthogonal, Convexifier::Polygon],
        planners: vec![Planner::Route],
    };
    let one = sweep::run(
        &options,
        &sweep::make_fields(&options).expect("fields"),
        &|| {},
    );
    assert_eq!(one.flights.len(), 10);
    let mut parts = Vec::new();
    // Out of order, as shards come back.
    for k in [2, 3, 1] {
        let shard = Shard::parse(&format!("{k}/3")).expect("a shard");
        let options = SweepOptions {
            shard: Some(shard),
            ..options.clone()
        };
        let fields = sweep::make_fields(&options).expect("fields");
        assert!(fields.iter().all(|f| f.index % 3 == k - 1));
        let result = sweep::run(&options, &fields, &|| {});
        let json = serde_json::to_string_pretty(&result).expect("JSON");
        parts.push(serde_json::from_str::<SweepResult>(&json).expect("read back"));
    }
    let merged = sweep::merge(&parts).expect("merged");
    assert_eq!(untimed(merged.clone()), untimed(one.clone()));
    assert_eq!(sweep::table(&merged), sweep::table(&one));
    // A shard missing, or given twice, is refused.
    let error = sweep::merge(&parts[..2]).expect_err("a shard missing");
    assert!(error.contains("shard 1/3 is missing"), "{error}");
    let twice = [parts[0].clone(), parts[0].clone(), parts[1].clone()];
    let error = sweep::merge(&twice).expect_err("a shard twice");
    assert!(error.contains("given twice"), "{error}");
    for bad in ["0/3", "4/3", "3", "a/b"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
}
