//! Plane geometry the convexifiers and the route planner need: points,
//! axis-aligned rectangles, segments (obstacle faces), half-planes, convex
//! obstacles as half-plane sets ([`ConvexObstacles`]) and the nearest point
//! of free space ([`nearest_free_point`]).
//!
//! Nothing here panics or allocates, whatever the input: degenerate
//! segments and polygons (zero length, zero width, collinear) give defined
//! answers, and NaN propagates to results the callers check.

use core::ops::{Add, Mul, Neg, Sub};

use crate::math::{clamp, hypot, sqrt};

/// A point or a vector in the plane (metres).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Vec2 {
        Vec2 { x, y }
    }

    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the 3-D cross product.
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }

    pub fn norm(self) -> f64 {
        hypot(self.x, self.y)
    }

    /// The vector turned a quarter turn anticlockwise.
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }

    /// Unit vector along `self`, or `None` when shorter than `eps`.
    pub fn unit(self, eps: f64) -> Option<Vec2> {
        let n = self.norm();
        (n > eps).then(|| self * (1.0 / n))
    }

    /// Component `axis` (0 = x, 1 = y).
    pub fn get(self, axis: usize) -> f64 {
        if axis == 0 { self.x } else { self.y }
    }

    pub fn set(&mut self, axis: usize, v: f64) {
        if axis == 0 { self.x = v } else { self.y = v }
    }

    /// The vector rotated by the angle whose cosine and sine are given.
    pub fn rotated(self, cos: f64, sin: f64) -> Vec2 {
        Vec2::new(cos * self.x - sin * self.y, sin * self.x + cos * self.y)
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

/// An axis-aligned rectangle `min <= p <= max` (componentwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub min: Vec2,
    pub max: Vec2,
}

impl Rect {
    pub const fn new(min: Vec2, max: Vec2) -> Rect {
        Rect { min, max }
    }

    /// Grown by `margin` on every side (negative: shrunk).
    pub fn inflated(self, margin: f64) -> Rect {
        Rect::new(
            self.min - Vec2::new(margin, margin),
            self.max + Vec2::new(margin, margin),
        )
    }

    /// Whether `p` lies strictly inside.
    pub fn contains_strictly(&self, p: Vec2) -> bool {
        p.x > self.min.x && p.x < self.max.x && p.y > self.min.y && p.y < self.max.y
    }

    /// Whether the interiors of the two rectangles meet (touching sides do not).
    pub fn interiors_overlap(&self, o: &Rect) -> bool {
        self.min.x < o.max.x && o.min.x < self.max.x && self.min.y < o.max.y && o.min.y < self.max.y
    }

    /// The point of the rectangle nearest to `p` (`p` clamped to it). With
    /// crossed sides (`min > max`) the result is on the `max` side
    /// ([`crate::math::clamp`]); never a panic.
    pub fn nearest_point(&self, p: Vec2) -> Vec2 {
        Vec2::new(
            clamp(p.x, self.min.x, self.max.x),
            clamp(p.y, self.min.y, self.max.y),
        )
    }

    /// Finite corners with `min <= max` on both axes.
    pub fn is_valid(&self) -> bool {
        self.min.is_finite()
            && self.max.is_finite()
            && self.min.x <= self.max.x
            && self.min.y <= self.max.y
    }

    /// Whether `p` lies inside or on the boundary.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    pub fn min_along(&self, axis: usize) -> f64 {
        self.min.get(axis)
    }

    pub fn max_along(&self, axis: usize) -> f64 {
        self.max.get(axis)
    }

    /// The four sides as segments, anticlockwise from the bottom side.
    pub fn sides(&self) -> [Segment; 4] {
        let c = self.corners();
        [
            Segment::new(c[0], c[1]),
            Segment::new(c[1], c[2]),
            Segment::new(c[2], c[3]),
            Segment::new(c[3], c[0]),
        ]
    }

    /// Corners anticlockwise from `min`.
    pub fn corners(&self) -> [Vec2; 4] {
        [
            self.min,
            Vec2::new(self.max.x, self.min.y),
            self.max,
            Vec2::new(self.min.x, self.max.y),
        ]
    }
}

/// A line segment from `a` to `b`: one face of an obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub a: Vec2,
    pub b: Vec2,
}

impl Segment {
    pub const fn new(a: Vec2, b: Vec2) -> Segment {
        Segment { a, b }
    }

    /// The point of the segment nearest to `p`.
    pub fn nearest_point(&self, p: Vec2) -> Vec2 {
        let d = self.b - self.a;
        let len2 = d.dot(d);
        if len2 == 0.0 {
            return self.a;
        }
        let t = clamp((p - self.a).dot(d) / len2, 0.0, 1.0);
        self.a + d * t
    }

    /// Euclidean distance from `p` to the segment.
    pub fn distance_to(&self, p: Vec2) -> f64 {
        (p - self.nearest_point(p)).norm()
    }

    /// Whether the two closed segments share a point (crossing, touching,
    /// or overlapping when collinear).
    pub fn intersects(&self, o: &Segment) -> bool {
        let d1 = orientation(o.a, o.b, self.a);
        let d2 = orientation(o.a, o.b, self.b);
        let d3 = orientation(self.a, self.b, o.a);
        let d4 = orientation(self.a, self.b, o.b);
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        let on = |d: f64, s: &Segment, p: Vec2| d == 0.0 && within_box(s, p);
        on(d1, o, self.a) || on(d2, o, self.b) || on(d3, self, o.a) || on(d4, self, o.b)
    }

    /// The outward unit normal of an obstacle face whose interior is on the
    /// left of `a -> b` (anticlockwise polygons), or `None` when the face
    /// has no length.
    pub fn outward_normal(&self) -> Option<Vec2> {
        let e = self.b - self.a;
        Vec2::new(e.y, -e.x).unit(0.0)
    }
}

/// Twice the signed area of the triangle `a b c` (positive anticlockwise).
fn orientation(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b - a).cross(c - a)
}

/// `p` within the bounding box of `s` (for collinear points).
fn within_box(s: &Segment, p: Vec2) -> bool {
    p.x >= s.a.x.min(s.b.x)
        && p.x <= s.a.x.max(s.b.x)
        && p.y >= s.a.y.min(s.b.y)
        && p.y <= s.a.y.max(s.b.y)
}

/// The half-plane `normal . p <= offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    /// Outward unit normal.
    pub normal: Vec2,
    pub offset: f64,
}

impl HalfPlane {
    /// Signed distance of `p` outside the boundary (negative inside).
    pub fn excess(&self, p: Vec2) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// The nearest point to `p` of the convex polygon with anticlockwise `vertices`.
/// (`p` itself for an empty list).
pub fn nearest_point_of_convex_polygon(vertices: &[Vec2], p: Vec2) -> Vec2 {
    let edges = || {
        vertices
            .iter()
            .zip(vertices.iter().cycle().skip(1))
            .map(|(a, b)| Segment::new(*a, *b))
    };
    if edges().all(|e| (e.b - e.a).cross(p - e.a) >= 0.0) {
        return p;
    }
    let mut best = p;
    let mut best_d = f64::INFINITY;
    for e in edges() {
        let q = e.nearest_point(p);
        let d = (q - p).norm();
        if d < best_d {
            best_d = d;
            best = q;
        }
    }
    best
}

/// The larger `s >= 0` with `|c + s u - p| = r` when `|c - p| < r`
/// (where the ray from `c` along `u` leaves the disc of radius `r` about `p`);
/// `0` when `c` is not inside the disc, infinity when `u` is zero.
pub fn ray_exit_from_disc(c: Vec2, u: Vec2, p: Vec2, r: f64) -> f64 {
    let w = c - p;
    let uu = u.dot(u);
    let c0 = w.dot(w) - r * r;
    if c0 >= 0.0 {
        return 0.0;
    }
    if uu == 0.0 {
        return f64::INFINITY;
    }
    let half_b = w.dot(u);
    (-half_b + sqrt(half_b * half_b - uu * c0)) / uu
}

/// Convex obstacles, each the intersection of half-planes: a point is
/// strictly inside obstacle `i` when it is strictly inside every one of its
/// half-planes. Borrowed views implement it (a slice of rectangles, a
/// [`crate::map::FaceMap`]), so no obstacle list is copied.
pub trait ConvexObstacles {
    /// How many obstacles.
    fn obstacle_count(&self) -> usize;
    /// Half-plane `k` of obstacle `i` (`None` past the last one, or for a
    /// face without length, which bounds nothing).
    fn half_plane(&self, i: usize, k: usize) -> Option<HalfPlane>;
    /// Half-planes of obstacle `i`, an upper bound on `k` for [`Self::half_plane`].
    fn half_plane_count(&self, i: usize) -> usize;

    /// Whether `p` is strictly inside obstacle `i` grown by `clearance`
    /// (every face moved out by it; a point on that boundary is not inside).
    fn contains(&self, i: usize, p: Vec2, clearance: f64) -> bool {
        let mut any = false;
        for k in 0..self.half_plane_count(i) {
            if let Some(h) = self.half_plane(i, k) {
                any = true;
                // NaN counts as outside.
                let within = h.excess(p) < clearance;
                if !within {
                    return false;
                }
            }
        }
        any
    }

    /// Whether `p` is inside any obstacle grown by `clearance`.
    fn any_contains(&self, p: Vec2, clearance: f64) -> bool {
        (0..self.obstacle_count()).any(|i| self.contains(i, p, clearance))
    }
}

impl ConvexObstacles for [Rect] {
    fn obstacle_count(&self) -> usize {
        self.len()
    }

    fn half_plane(&self, i: usize, k: usize) -> Option<HalfPlane> {
        let r = self.get(i)?;
        let (normal, offset) = match k {
            0 => (Vec2::new(1.0, 0.0), r.max.x),
            1 => (Vec2::new(0.0, 1.0), r.max.y),
            2 => (Vec2::new(-1.0, 0.0), -r.min.x),
            3 => (Vec2::new(0.0, -1.0), -r.min.y),
            _ => return None,
        };
        Some(HalfPlane { normal, offset })
    }

    fn half_plane_count(&self, _: usize) -> usize {
        4
    }
}

/// How far beyond the grown face lines [`nearest_free_point`] puts its
/// candidates (m), so that round-off cannot leave one just inside.
pub const FREE_TOLERANCE: f64 = 1e-9;

/// Most face lines near the vehicle whose crossings [`nearest_free_point`]
/// tries; further ones are left out (the answer is then a projection).
const NEAR_LINES: usize = 64;

/// A point near the point nearest to `p` that lies in `arena` shrunk by
/// `clearance` and is not inside any obstacle grown by `clearance` (grown by
/// moving each face out: mitred corners): `p` itself when it is free; else
/// within [`FREE_TOLERANCE`] beyond that boundary. `None` when there is no
/// such point or the input is not finite.
///
/// The nearest free point lies on a grown face line or at a crossing of two
/// (the boundary of free space is made of them), so the candidates are the
/// projections of `p` onto every line and the crossings of the lines that
/// come within the best projection's distance of `p` (a crossing lies on
/// both of its lines, so it is at least as far as either). Cost: `O(L^2)`
/// for `L` face lines, and `O(k^2 L)` for the `k` lines near `p`.
pub fn nearest_free_point<O: ConvexObstacles + ?Sized>(
    p: Vec2,
    arena: Rect,
    obstacles: &O,
    clearance: f64,
) -> Option<Vec2> {
    if !p.is_finite() || !clearance.is_finite() || clearance < 0.0 {
        return None;
    }
    let room = arena.inflated(-clearance);
    let free = |q: Vec2| q.is_finite() && room.contains(q) && !obstacles.any_contains(q, clearance);
    if free(p) {
        return Some(p);
    }
    let reach_out = clearance + FREE_TOLERANCE;
    let inner = arena.inflated(-reach_out);
    if !inner.is_valid() {
        return None;
    }
    let walls = [
        HalfPlane {
            normal: Vec2::new(1.0, 0.0),
            offset: inner.max.x,
        },
        HalfPlane {
            normal: Vec2::new(0.0, 1.0),
            offset: inner.max.y,
        },
        HalfPlane {
            normal: Vec2::new(-1.0, 0.0),
            offset: -inner.min.x,
        },
        HalfPlane {
            normal: Vec2::new(0.0, -1.0),
            offset: -inner.min.y,
        },
    ];
    let grown = (0..obstacles.obstacle_count()).flat_map(|i| {
        (0..obstacles.half_plane_count(i)).filter_map(move |k| {
            obstacles.half_plane(i, k).map(|h| HalfPlane {
                normal: h.normal,
                offset: h.offset + reach_out,
            })
        })
    });
    let lines = || walls.iter().copied().chain(grown.clone());
    let mut best: Option<(f64, Vec2)> = None;
    let consider = |q: Vec2, best: &mut Option<(f64, Vec2)>| {
        let d = (q - p).norm();
        if best.is_none_or(|(bd, _)| d < bd) && free(q) {
            *best = Some((d, q));
        }
    };
    for h in lines() {
        consider(p - h.normal * h.excess(p), &mut best);
    }
    let reach = best.map_or(f64::INFINITY, |(d, _)| d);
    let mut near = [walls[0]; NEAR_LINES];
    let mut count = 0;
    for h in lines().filter(|h| h.excess(p).abs() <= reach) {
        if let Some(slot) = near.get_mut(count) {
            *slot = h;
            count += 1;
        }
    }
    let near = near.get(..count).unwrap_or(&[]);
    for (a, ha) in near.iter().enumerate() {
        for hb in near.iter().skip(a + 1) {
            let det = ha.normal.cross(hb.normal);
            if det.abs() < 1e-12 {
                continue;
            }
            // n_a . q = o_a and n_b . q = o_b, by Cramer's rule.
            let q = Vec2::new(
                (ha.offset * hb.normal.y - hb.offset * ha.normal.y) / det,
                (ha.normal.x * hb.offset - hb.normal.x * ha.offset) / det,
            );
            consider(q, &mut best);
        }
    }
    best.map(|(_, q)| q)
}
