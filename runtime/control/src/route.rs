//! The route planner above the convexifiers (the paper's future work,
//! sections II and V: dead ends "fixed by a higher-level planner").
//!
//! 1. **Map.** The planner knows a face of the [`FaceMap`] once the vehicle
//!    has been within the sensing radius of it (or from the start with
//!    `known_map`); what has not been seen is free (optimistic). The walls
//!    are always known.
//! 2. **Graph.** A visibility graph: besides the start and the goal, every
//!    known obstacle face gives three nodes: its two ends moved out along
//!    its outward normal by `clearance`, and its first end moved out by
//!    `clearance` along the bisector of its and the previous face's
//!    normals. So each corner has three nodes round it, and a route turns a
//!    sharp (mitred) corner on a circle-like path instead of a spike. Nodes
//!    inside a known obstacle or outside the arena are left out. An edge is
//!    a segment between two nodes that stays `edge_clearance` from every
//!    known face and wall (a gap narrower than twice that is closed: a
//!    convexifier could not fly through it); edges from the start or to the
//!    goal need only half their own distance to the nearest face, if less,
//!    so a vehicle next to a wall still has a route.
//! 3. **Search.** A* with the straight-line distance to the goal as the
//!    heuristic (admissible, so the route is the shortest in the graph);
//!    edges are tested when a node is expanded, not beforehand.
//! 4. **Carrot.** The convexifier's target is the farthest point along the
//!    route, at most `lookahead` along it, that the vehicle can see (the
//!    segment from the vehicle to it keeps the start's edge clearance): a
//!    route vertex,
//!    or the farthest seen point of the leg after the last seen vertex
//!    (bisection). So a convexifier never heads for a point behind an
//!    obstacle it knows of.
//! 5. **Replanning** from the vehicle's position when a face comes into
//!    view, every `replan_steps` steps, and when progress stalls (the length
//!    left along the route has not dropped by `stall_progress` in
//!    `stall_steps` steps). A stall also bars the route's first node from
//!    the next plans (up to [`MAX_BARRED`] nodes), or, on a straight route,
//!    the straight line; bars are forgotten when a face comes into view.
//!    So the planner tries another way round, like the paper's list of
//!    explored polytopes.
//!
//! `no_std`, no allocation: the graph lives in fixed-capacity arrays
//! ([`MAX_FACES`] obstacle faces); a map with more obstacle faces than that
//! is not planned over (the carrot is the target, [`RouteStatus::OverCapacity`]).
//! Nothing here panics: indices are checked, and input that is not finite
//! makes the carrot the target with [`RouteStatus::NoRoute`].

use crate::config::{ConfigError, check, in_left_open};
use crate::geometry::{ConvexObstacles, Segment, Vec2, nearest_free_point};

use crate::map::FaceMap;

/// Most obstacle faces the planner handles (walls are not counted).
pub const MAX_FACES: usize = 256;
/// Nodes per obstacle face (module doc, step 2).
const NODES_PER_FACE: usize = 3;
/// Nodes: the start, the goal and three per obstacle face.
pub const MAX_NODES: usize = 2 + NODES_PER_FACE * MAX_FACES;
/// Most route points kept (the route's length is computed in full).
pub const MAX_ROUTE: usize = 64;
/// Most nodes barred after stalls at once.
pub const MAX_BARRED: usize = 16;

/// Bisection steps for the farthest seen point of a leg (2^-16 of it).
const CARROT_BISECTIONS: u32 = 16;

const START: usize = 0;
const GOAL: usize = 1;

/// Planner settings, checked by [`RoutePlanner::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteConfig {
    /// How far outside the (inflated) faces the route's corners lie (m), in [0, 1].
    pub clearance: f64,
    /// How far every leg of the route stays from the faces (m), in
    /// [0, `clearance`]; 0 lets legs touch them.
    pub edge_clearance: f64,
    /// Faces within this distance of the vehicle become known (m), in (0, 1000].
    pub sensing_radius: f64,
    /// Know every face from the start (the scenario's `known_map`).
    pub known_map: bool,
    /// The carrot is at most this far along the route (m), in (0, 1000].
    pub lookahead: f64,
    /// Replan at least this often (control steps), at least 1.
    pub replan_steps: u32,
    /// Progress expected along the route (m) within `stall_steps`, finite, >= 0.
    pub stall_progress: f64,
    /// Steps without that progress that count as a stall, at least 1.
    pub stall_steps: u32,
}

impl Default for RouteConfig {
    fn default() -> Self {
        RouteConfig {
            clearance: 0.15,
            edge_clearance: 0.1,
            sensing_radius: 2.0,
            known_map: false,
            lookahead: 2.0,
            replan_steps: 20,
            stall_progress: 0.1,
            stall_steps: 80,
        }
    }
}

impl RouteConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.clearance.is_finite() && (0.0..=1.0).contains(&self.clearance),
            "RouteConfig.clearance",
            "a length in [0, 1] m",
        )?;
        check(
            self.edge_clearance.is_finite()
                && self.edge_clearance >= 0.0
                && self.edge_clearance <= self.clearance,
            "RouteConfig.edge_clearance",
            "a length in [0, clearance] m",
        )?;
        check(
            in_left_open(self.sensing_radius, 0.0, 1000.0),
            "RouteConfig.sensing_radius",
            "a length in (0, 1000] m",
        )?;
        check(
            in_left_open(self.lookahead, 0.0, 1000.0),
            "RouteConfig.lookahead",
            "a length in (0, 1000] m",
        )?;
        check(
            self.replan_steps >= 1,
            "RouteConfig.replan_steps",
            "at least 1",
        )?;
        check(
            self.stall_progress.is_finite() && self.stall_progress >= 0.0,
            "RouteConfig.stall_progress",
            "a finite, non-negative length",
        )?;
        check(
            self.stall_steps >= 1,
            "RouteConfig.stall_steps",
            "at least 1",
        )
    }
}

/// How the last plan went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RouteStatus {
    /// The goal is in sight of the start: the route is the straight line.
    Direct,
    /// A route around the known obstacles.
    Route,
    /// No route in the graph (or the goal is not free): the carrot is the target.
    NoRoute,
    /// The map has more than [`MAX_FACES`] obstacle faces: the carrot is the target.
    OverCapacity,
}

/// What one step of the planner gives the convexifier.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Carrot {
    /// The convexifier's target this step.
    pub point: Vec2,
    pub status: RouteStatus,
    /// Whether the route was planned again this step.
    pub replanned: bool,
    /// Length left along the route from the vehicle (m), through the carrot.
    pub remaining: f64,
}

/// A* over the visibility graph of the known faces; see the module doc.
#[derive(Clone, Debug)]
pub struct RoutePlanner {
    config: RouteConfig,
    known: [bool; MAX_FACES],
    /// A face came into view since the last plan.
    news: bool,
    barred: [usize; MAX_BARRED],
    barred_count: usize,
    /// The straight line from the start to the goal is barred.
    direct_barred: bool,
    route: [Vec2; MAX_ROUTE],
    route_len: usize,
    route_length: f64,
    status: RouteStatus,
    planned: bool,
    steps_since_plan: u32,
    /// Least length left seen since `stall_clock` was reset, and steps since.
    best_remaining: f64,
    stall_clock: u32,
    stalls: u32,
    plans: u32,
    // A* workspace.
    cost: [f64; MAX_NODES],
    parent: [u16; MAX_NODES],
    closed: [bool; MAX_NODES],
    usable: [bool; MAX_NODES],
    points: [Vec2; MAX_NODES],
}

impl RoutePlanner {
    pub fn new(config: RouteConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(RoutePlanner {
            config,
            known: [config.known_map; MAX_FACES],
            news: true,
            barred: [0; MAX_BARRED],
            barred_count: 0,
            direct_barred: false,
            route: [Vec2::ZERO; MAX_ROUTE],
            route_len: 0,
            route_length: 0.0,
            status: RouteStatus::NoRoute,
            planned: false,
            steps_since_plan: 0,
            best_remaining: f64::INFINITY,
            stall_clock: 0,
            stalls: 0,
            plans: 0,
            cost: [f64::INFINITY; MAX_NODES],
            parent: [0; MAX_NODES],
            closed: [false; MAX_NODES],
            usable: [false; MAX_NODES],
            points: [Vec2::ZERO; MAX_NODES],
        })
    }

    pub fn config(&self) -> &RouteConfig {
        &self.config
    }

    /// Forget the route and what was sensed (a new flight).
    pub fn reset(&mut self) {
        if let Ok(fresh) = RoutePlanner::new(self.config) {
            *self = fresh;
        }
    }

    /// The points of the last route, from where it was planned to the goal
    /// (at most [`MAX_ROUTE`]).
    pub fn route(&self) -> &[Vec2] {
        self.route.get(..self.route_len).unwrap_or(&[])
    }

    /// The whole length of the last route (m); infinite without one.
    pub fn route_length(&self) -> f64 {
        self.route_length
    }

    pub fn status(&self) -> RouteStatus {
        self.status
    }

    /// Plans made, and stalls detected, since the start.
    pub fn plans(&self) -> u32 {
        self.plans
    }

    pub fn stalls(&self) -> u32 {
        self.stalls
    }

    /// Whether obstacle face `f` of the map is known.
    pub fn knows(&self, f: usize) -> bool {
        self.known.get(f).copied().unwrap_or(false)
    }

    /// One control step: sense from `position`, replan when due, and return
    /// the convexifier's target on the way to `target`.
    pub fn carrot(&mut self, position: Vec2, target: Vec2, map: &FaceMap) -> Carrot {
        let direct = |status| Carrot {
            point: target,
            status,
            replanned: false,
            remaining: (target - position).norm(),
        };
        if !(position.is_finite() && target.is_finite()) {
            return direct(RouteStatus::NoRoute);
        }
        let faces = obstacle_faces(map);
        if faces > MAX_FACES {
            self.status = RouteStatus::OverCapacity;
            return direct(RouteStatus::OverCapacity);
        }
        self.sense(position, map, faces);
        self.steps_since_plan = self.steps_since_plan.saturating_add(1);
        let stalled = self.stall_clock >= self.config.stall_steps;
        if stalled {
            self.stalls = self.stalls.saturating_add(1);
            self.bar_first_node(map, faces);
        }
        let news = self.news;
        let due =
            !self.planned || news || stalled || self.steps_since_plan >= self.config.replan_steps;
        if due {
            self.plan(position, target, map);
        }
        let (point, remaining) = match self.status {
            RouteStatus::Direct | RouteStatus::Route => self.follow(position, map, faces),
            _ => (target, (target - position).norm()),
        };
        // A new route restarts the stall clock.
        self.watch_progress(remaining, stalled || news || !self.planned);
        Carrot {
            point,
            status: self.status,
            replanned: due,
            remaining,
        }
    }

    /// Plan from `from` to `target` now, with what is known; the route's
    /// length, or infinity without a route.
    pub fn plan(&mut self, from: Vec2, target: Vec2, map: &FaceMap) -> f64 {
        self.planned = true;
        self.news = false;
        self.steps_since_plan = 0;
        self.plans = self.plans.saturating_add(1);
        self.route_len = 0;
        self.route_length = f64::INFINITY;
        let faces = obstacle_faces(map);
        if faces > MAX_FACES {
            self.status = RouteStatus::OverCapacity;
            return f64::INFINITY;
        }
        let start = nearest_free_point(from, map.arena(), map, 0.0).unwrap_or(from);
        if !crate::map::is_free(map, target) || !target.is_finite() {
            self.status = RouteStatus::NoRoute;
            return f64::INFINITY;
        }
        let ends = self
            .end_clearance(start, map, faces)
            .min(self.end_clearance(target, map, faces));
        if !self.direct_barred && self.sees(start, target, ends, map, faces) {
            self.status = RouteStatus::Direct;
            self.push_route(&[start, target]);
            self.route_length = (target - start).norm();
            return self.route_length;
        }
        self.search(start, target, map, faces);
        self.route_length
    }

    /// Mark the faces within the sensing radius of `p` as known; news
    /// also lifts the bars of earlier stalls.
    fn sense(&mut self, p: Vec2, map: &FaceMap, faces: usize) {
        let r = self.config.sensing_radius;
        let seen = map.faces().iter().take(faces).zip(self.known.iter_mut());
        for (face, known) in seen {
            if !*known && face.distance_to(p) <= r {
                *known = true;
                self.news = true;
                self.barred_count = 0;
                self.direct_barred = false;
            }
        }
    }

    /// Whether face `f` is known: a wall (after the `faces` obstacle faces)
    /// or a sensed obstacle face.
    fn face_known(&self, f: usize, faces: usize) -> bool {
        f >= faces || self.knows(f)
    }

    /// Whether the segment `a b` meets no known face (walls included) and
    /// stays `clearance` from them.
    fn sees(&self, a: Vec2, b: Vec2, clearance: f64, map: &FaceMap, faces: usize) -> bool {
        let s = Segment::new(a, b);
        map.faces()
            .iter()
            .enumerate()
            .filter(|(f, _)| self.face_known(*f, faces))
            .all(|(_, face)| {
                !s.intersects(face) && (clearance <= 0.0 || distance(&s, face) >= clearance)
            })
    }

    /// The clearance an edge from `p` (the start or the goal) needs: the
    /// edge clearance, or half of `p`'s own distance to the known faces.
    fn end_clearance(&self, p: Vec2, map: &FaceMap, faces: usize) -> f64 {
        let nearest = map
            .faces()
            .iter()
            .enumerate()
            .filter(|(f, _)| self.face_known(*f, faces))
            .map(|(_, face)| face.distance_to(p))
            .fold(f64::INFINITY, f64::min);
        self.config.edge_clearance.min(0.5 * nearest)
    }

    /// Whether `p` is free of the obstacles the planner has seen part of
    /// (their whole shape counts: a face in view shows the obstacle) and
    /// inside the arena.
    fn free_of_known(&self, p: Vec2, map: &FaceMap) -> bool {
        if !(p.is_finite() && map.arena().contains(p)) {
            return false;
        }
        let mut first = 0;
        for i in 0..map.obstacle_count() {
            let n = map.obstacle(i).len();
            let seen = (first..first + n).any(|f| self.knows(f));
            if seen && map.contains(i, p, 0.0) {
                return false;
            }
            first += n;
        }
        true
    }

    /// Node `n`: the start, the goal, or an end of an obstacle face moved out.
    fn node(&self, n: usize, start: Vec2, goal: Vec2, map: &FaceMap) -> Option<Vec2> {
        match n {
            START => Some(start),
            GOAL => Some(goal),
            _ => {
                let f = (n - 2) / NODES_PER_FACE;
                if !self.knows(f) {
                    return None;
                }
                let face = map.faces().get(f)?;
                let normal = face.outward_normal()?;
                let c = self.config.clearance;
                match (n - 2) % NODES_PER_FACE {
                    0 => Some(face.a + normal * c),
                    1 => Some(face.b + normal * c),
                    _ => {
                        // The corner at `a`, shared with the previous face.
                        let previous = previous_face(map, f)?;
                        let before = map.faces().get(previous)?.outward_normal()?;
                        let bisector = (before + normal).unit(1e-9)?;
                        Some(face.a + bisector * c)
                    }
                }
            }
        }
    }

    fn search(&mut self, start: Vec2, goal: Vec2, map: &FaceMap, faces: usize) {
        let nodes = 2 + NODES_PER_FACE * faces;
        let start_clearance = self.end_clearance(start, map, faces);
        let goal_clearance = self.end_clearance(goal, map, faces);
        for n in 0..MAX_NODES {
            let point = self.node(n, start, goal, map);
            let usable = n < nodes
                && !self.is_barred(n)
                && point.is_some_and(|p| n < 2 || self.free_of_known(p, map));
            if let (Some(u), Some(c), Some(closed), Some(slot)) = (
                self.usable.get_mut(n),
                self.cost.get_mut(n),
                self.closed.get_mut(n),
                self.points.get_mut(n),
            ) {
                *u = usable;
                *c = f64::INFINITY;
                *closed = false;
                *slot = point.unwrap_or(Vec2::ZERO);
            }
        }
        if let Some(c) = self.cost.get_mut(START) {
            *c = 0.0;
        }
        let heuristic = |p: Vec2| (goal - p).norm();
        loop {
            // The open node with the least cost plus heuristic.
            let mut best: Option<(f64, usize, Vec2)> = None;
            for n in 0..nodes {
                let open = self.usable.get(n).copied().unwrap_or(false)
                    && !self.closed.get(n).copied().unwrap_or(true);
                let g = self.cost.get(n).copied().unwrap_or(f64::INFINITY);
                if !open || !g.is_finite() {
                    continue;
                }
                if let Some(&p) = self.points.get(n) {
                    let f = g + heuristic(p);
                    if best.is_none_or(|(bf, _, _)| f < bf) {
                        best = Some((f, n, p));
                    }
                }
            }
            let Some((_, u, pu)) = best else {
                self.status = RouteStatus::NoRoute;
                return;
            };
            if u == GOAL {
                self.reconstruct();
                return;
            }
            if let Some(c) = self.closed.get_mut(u) {
                *c = true;
            }
            let gu = self.cost.get(u).copied().unwrap_or(f64::INFINITY);
            for v in 0..nodes {
                let candidate = self.usable.get(v).copied().unwrap_or(false)
                    && !self.closed.get(v).copied().unwrap_or(true)
                    && !(self.direct_barred && u == START && v == GOAL);
                if !candidate {
                    continue;
                }
                let Some(&pv) = self.points.get(v) else {
                    continue;
                };
                let g = gu + (pv - pu).norm();
                let clearance = match (u, v) {
                    (START, GOAL) | (GOAL, START) => start_clearance.min(goal_clearance),
                    (START, _) | (_, START) => start_clearance,
                    (GOAL, _) | (_, GOAL) => goal_clearance,
                    _ => self.config.edge_clearance,
                };
                if g < self.cost.get(v).copied().unwrap_or(f64::NEG_INFINITY)
                    && self.sees(pu, pv, clearance, map, faces)
                    && let (Some(c), Some(parent)) = (self.cost.get_mut(v), self.parent.get_mut(v))
                {
                    *c = g;
                    // Fits: MAX_NODES is below u16::MAX.
                    *parent = u as u16;
                }
            }
        }
    }

    /// The route from the parents of the goal back to the start.
    fn reconstruct(&mut self) {
        // Walk back once to count, so the kept points are the first ones.
        let mut count = 1;
        let mut n = GOAL;
        while n != START && count <= MAX_NODES {
            n = usize::from(self.parent.get(n).copied().unwrap_or(0));
            count += 1;
        }
        let mut points = [Vec2::ZERO; MAX_ROUTE];
        let mut n = GOAL;
        let mut index = count;
        while index > 0 {
            index -= 1;
            if let (Some(slot), Some(p)) = (points.get_mut(index), self.points.get(n)) {
                *slot = *p;
            }
            if n == START {
                break;
            }
            n = usize::from(self.parent.get(n).copied().unwrap_or(0));
        }
        let kept = count.min(MAX_ROUTE);
        self.push_route(points.get(..kept).unwrap_or(&[]));
        self.route_length = self.cost.get(GOAL).copied().unwrap_or(f64::INFINITY);
        self.status = RouteStatus::Route;
    }

    fn push_route(&mut self, points: &[Vec2]) {
        self.route_len = 0;
        for (slot, p) in self.route.iter_mut().zip(points) {
            *slot = *p;
            self.route_len += 1;
        }
    }

    /// The carrot (module doc, step 4) and the length left through it.
    fn follow(&self, p: Vec2, map: &FaceMap, faces: usize) -> (Vec2, f64) {
        let route = self.route();
        let Some(&first) = route.first() else {
            return (p, 0.0);
        };
        let clearance = self.end_clearance(p, map, faces);
        // The farthest seen route vertex within the lookahead.
        let mut along = 0.0;
        let mut seen = 0;
        let mut previous = first;
        for (i, v) in route.iter().enumerate().skip(1) {
            along += (*v - previous).norm();
            previous = *v;
            if along > self.config.lookahead {
                break;
            }
            if self.sees(p, *v, clearance, map, faces) {
                seen = i;
            }
        }
        let base = route.get(seen).copied().unwrap_or(first);
        let mut carrot = base;
        if let Some(&next) = route.get(seen + 1) {
            // Bisection for the farthest seen point of the next leg.
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..CARROT_BISECTIONS {
                let mid = 0.5 * (lo + hi);
                if self.sees(p, base + (next - base) * mid, clearance, map, faces) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            carrot = base + (next - base) * lo;
        }
        let mut remaining = (carrot - p).norm();
        let mut from = carrot;
        for v in route.iter().skip(seen + 1) {
            remaining += (*v - from).norm();
            from = *v;
        }
        (carrot, remaining)
    }

    /// Stall detection (module doc, step 5).
    fn watch_progress(&mut self, remaining: f64, restart: bool) {
        if restart || remaining < self.best_remaining - self.config.stall_progress {
            self.best_remaining = remaining;
            self.stall_clock = 0;
        } else {
            self.stall_clock = self.stall_clock.saturating_add(1);
        }
    }

    fn is_barred(&self, n: usize) -> bool {
        n >= 2 && self.barred.iter().take(self.barred_count).any(|b| *b == n)
    }

    /// Bar the first node of the route after the start (when the bars are
    /// full, the oldest goes).
    fn bar_first_node(&mut self, map: &FaceMap, faces: usize) {
        if self.status == RouteStatus::Direct {
            self.direct_barred = true;
            return;
        }
        let Some(&next) = self.route().get(1) else {
            return;
        };
        for n in 2..2 + NODES_PER_FACE * faces {
            let here = self.node(n, Vec2::ZERO, Vec2::ZERO, map);
            if here == Some(next) && !self.is_barred(n) {
                if self.barred_count == MAX_BARRED {
                    self.barred.rotate_left(1);
                    self.barred_count -= 1;
                }
                if let Some(slot) = self.barred.get_mut(self.barred_count) {
                    *slot = n;
                    self.barred_count += 1;
                }
                return;
            }
        }
    }
}

/// The face before `f` round its obstacle (the last one for its first).
fn previous_face(map: &FaceMap, f: usize) -> Option<usize> {
    let i = map.obstacle_of(f)?;
    let first = match i.checked_sub(1) {
        Some(j) => (0..=j).map(|k| map.obstacle(k).len()).sum(),
        None => 0,
    };
    let count = map.obstacle(i).len();
    if f == first {
        Some(first + count - 1)
    } else {
        f.checked_sub(1)
    }
}

/// Distance between two segments that do not cross.
fn distance(s: &Segment, t: &Segment) -> f64 {
    s.distance_to(t.a)
        .min(s.distance_to(t.b))
        .min(t.distance_to(s.a))
        .min(t.distance_to(s.b))
}

/// Obstacle faces of the map (those before the walls).
fn obstacle_faces(map: &FaceMap) -> usize {
    let n = map.obstacle_count();
    (0..n).map(|i| map.obstacle(i).len()).sum()
}
