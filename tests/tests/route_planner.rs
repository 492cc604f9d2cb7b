//! The route planner and the random fields of `sweep`, against references
//! written here: the planner's shortest route equals Dijkstra's on a
//! visibility graph of the obstacles' own vertices (edges clipped against
//! each polygon, not through the planner's intersection test), fields are
//! deterministic and solvable, and a sweep of 100 fields (50 calm, 50
//! disturbed) arrives without a collision or a panic.

use fastmpc::fields;
use fastmpc::flight::{Convexifier, Planner};
use fastmpc::scenario::Scenario;
use fastmpc::sweep::{self, SweepOptions};
use fastmpc_control::Vec2;
use fastmpc_control::route::{RouteConfig, RoutePlanner, RouteStatus};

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

#[test]
fn random_fields_are_deterministic_and_solvable() {
    for index in [0, 5, 17] {
        for disturbed in [false, true] {
            let a = fields::field(3, index, disturbed).expect("a field");
            let b = fields::field(3, index, disturbed).expect("a field");
            assert_eq!(a.toml, b.toml);
            assert!(fields::solvable(&a.scenario));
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
            // The 1000-field sweeps of the README reach 99.5 % or more; 50
            // fields may miss 2 (seed 101's calm polygon row does).
            assert!(row.reached >= 48, "{name}: {row:?}");
            let median = row.median_time_ratio.expect("reached flights");
            assert!(median < 1.5, "{name}: median time ratio {median}");
        }
    }
}
