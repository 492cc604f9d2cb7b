//! The obstacle map the polygon convexifier and the route planner read:
//! inflated convex obstacles as faces, grouped by obstacle, and the flyable
//! arena. Borrowed (the caller owns the storage), checked once when made.

use crate::geometry::{ConvexObstacles, HalfPlane, Rect, Segment, Vec2};

/// Why a [`FaceMap`] cannot be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapError {
    /// A face or the arena has a coordinate that is not finite.
    NotFinite,
    /// The arena's `min` is not below its `max`.
    EmptyArena,
    /// The obstacle ends are not increasing, or point past the faces.
    BadGroups,
}

/// Faces of inflated convex obstacles and the walls around free space.
///
/// `faces[..ends[0]]` are obstacle 0's edges, `faces[ends[0]..ends[1]]`
/// obstacle 1's, and so on, each anticlockwise (interior on the left of
/// `a -> b`, so the outward normal is on the right). Faces after the last
/// end belong to no obstacle: walls (the flyable arena's sides) or faces
/// whose grouping is unknown; they block sight and shrink regions, but
/// nothing is inside them. A polygon that is not convex or not
/// anticlockwise gives wrong "inside" answers, never a panic.
#[derive(Clone, Copy, Debug)]
pub struct FaceMap<'a> {
    faces: &'a [Segment],
    ends: &'a [usize],
    arena: Rect,
}

impl<'a> FaceMap<'a> {
    /// A map of grouped obstacle faces (and trailing walls) in `arena`.
    pub fn new(faces: &'a [Segment], ends: &'a [usize], arena: Rect) -> Result<Self, MapError> {
        if !(arena.min.is_finite() && arena.max.is_finite()) {
            return Err(MapError::NotFinite);
        }
        if !(arena.min.x < arena.max.x && arena.min.y < arena.max.y) {
            return Err(MapError::EmptyArena);
        }
        if faces.iter().any(|f| !(f.a.is_finite() && f.b.is_finite())) {
            return Err(MapError::NotFinite);
        }
        let mut last = 0;
        for &e in ends {
            if e < last || e > faces.len() {
                return Err(MapError::BadGroups);
            }
            last = e;
        }
        Ok(FaceMap { faces, ends, arena })
    }

    /// No faces in the unit square: a map that cannot fail to be made.
    pub const fn empty() -> FaceMap<'static> {
        FaceMap {
            faces: &[],
            ends: &[],
            arena: Rect::new(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0)),
        }
    }

    /// Faces with no grouping (nothing is inside anything), in `arena`.
    pub fn ungrouped(faces: &'a [Segment], arena: Rect) -> Result<Self, MapError> {
        FaceMap::new(faces, &[], arena)
    }

    /// Every face, obstacles' and walls'.
    pub fn faces(&self) -> &'a [Segment] {
        self.faces
    }

    /// The flyable arena.
    pub fn arena(&self) -> Rect {
        self.arena
    }

    /// Faces of obstacle `i` (empty past the last).
    pub fn obstacle(&self, i: usize) -> &'a [Segment] {
        let start = match i.checked_sub(1) {
            Some(j) => self.ends.get(j).copied().unwrap_or(self.faces.len()),
            None => 0,
        };
        let end = self.ends.get(i).copied().unwrap_or(start);
        self.faces.get(start..end).unwrap_or(&[])
    }

    /// Index of the obstacle face `f` belongs to (`None` for walls).
    pub fn obstacle_of(&self, f: usize) -> Option<usize> {
        self.ends.iter().position(|&e| f < e)
    }
}

impl ConvexObstacles for FaceMap<'_> {
    fn obstacle_count(&self) -> usize {
        self.ends.len()
    }

    fn half_plane(&self, i: usize, k: usize) -> Option<HalfPlane> {
        let f = self.obstacle(i).get(k)?;
        let normal = f.outward_normal()?;
        Some(HalfPlane {
            normal,
            offset: normal.dot(f.a),
        })
    }

    fn half_plane_count(&self, i: usize) -> usize {
        self.obstacle(i).len()
    }
}

/// Whether `p` is free in `map`: inside its arena and outside every obstacle.
pub fn is_free(map: &FaceMap, p: Vec2) -> bool {
    p.is_finite() && map.arena().contains(p) && !map.any_contains(p, 0.0)
}
