//! Plane geometry the convexifiers need: points, axis-aligned rectangles,
//! segments (obstacle faces) and half-planes.

use core::ops::{Add, Mul, Neg, Sub};

use crate::math::{hypot, sqrt};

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

    /// The point of the rectangle nearest to `p`.
    pub fn clamp(&self, p: Vec2) -> Vec2 {
        Vec2::new(
            p.x.clamp(self.min.x, self.max.x),
            p.y.clamp(self.min.y, self.max.y),
        )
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
        let t = ((p - self.a).dot(d) / len2).clamp(0.0, 1.0);
        self.a + d * t
    }

    /// Euclidean distance from `p` to the segment.
    pub fn distance_to(&self, p: Vec2) -> f64 {
        (p - self.nearest_point(p)).norm()
    }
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
pub fn nearest_point_of_convex_polygon(vertices: &[Vec2], p: Vec2) -> Vec2 {
    let n = vertices.len();
    let inside =
        (0..n).all(|i| (vertices[(i + 1) % n] - vertices[i]).cross(p - vertices[i]) >= 0.0);
    if inside {
        return p;
    }
    let mut best = vertices[0];
    let mut best_d = f64::INFINITY;
    for i in 0..n {
        let q = Segment::new(vertices[i], vertices[(i + 1) % n]).nearest_point(p);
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
