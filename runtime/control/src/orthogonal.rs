//! Orthogonal convexification (paper section II.A): an obstacle-free
//! axis-aligned operating rectangle around the vehicle and a setpoint in it.
//!
//! The paper's steps, made exact:
//! 1. **Eq. 2-5.** Start from the arena (its walls limit the rectangle like
//!    obstacles). For every (inflated) obstacle `i`: if `xmin_i >= r_x` the
//!    right side becomes `min(right, xmin_i)` (eq. 2); if `xmax_i <= r_x` the
//!    left side becomes `max(left, xmax_i)` (eq. 3); likewise in y (eq. 4, 5).
//!    As in the paper every obstacle to one side counts, whatever its extent
//!    on the other axis. The result's interior meets no obstacle: an obstacle
//!    not separated in x (it straddles `r_x`) is separated in y, unless the
//!    vehicle is inside it.
//! 2. **Vehicle inside an inflated obstacle or outside the arena** (the
//!    paper does not say): the construction starts from the nearest point
//!    that is in the arena and outside every obstacle instead
//!    ([`crate::geometry::nearest_free_point`]: overlapping obstacles and
//!    walls included), so the rectangle stays obstacle-free, its sides stay
//!    in order (`min <= max`), and the soft position bounds pull the vehicle
//!    out. When no point is free the rectangle is that clamped position
//!    alone and the setpoint is it: the vehicle holds still.
//! 3. **Expansion towards the destination.** The primary axis is the one
//!    along which `|target - r|` is larger (x on a tie); in the loop, the
//!    previous step's expansion axis stays primary until the other axis's
//!    distance exceeds it by [`AXIS_HYSTERESIS`], since near the diagonal
//!    the rule would otherwise swap the rectangle (and jerk the setpoint)
//!    between two shapes from one step to the next. Expanding along an
//!    axis moves only the side facing the target, outwards to the nearest
//!    obstacle whose near side lies at or beyond it and whose extent on the
//!    other axis overlaps the rectangle's open interval there (or to the
//!    arena). "Cannot be expanded" means the target already lies within the
//!    rectangle's range on that axis, or the side cannot move by more than
//!    [`MIN_EXPANSION`]. Then the other axis is tried the same way; if
//!    neither moves, there is no expansion. One expansion at most.
//!    **A target next to a side** (the paper does not say; off unless
//!    [`OrthogonalConvexifier::with_side_room`] sets it, as flights with the
//!    route planner do): when nothing expanded because the target already
//!    lies within the rectangle, but within `side_room` of a side, the
//!    nearest such side that can move is moved out the same way. Otherwise a side set by an obstacle far along
//!    the other axis (eq. 2-5 count it whatever its extent) holds the
//!    target against the soft bound, whose barrier keeps the vehicle
//!    centimetres short of it, for good.
//! 4. **Setpoint.** The target if it is inside the (expanded) rectangle, else
//!    the rectangle's nearest point to it (the target clamped to it).

use crate::config::{ConfigError, check};
use crate::geometry::{ConvexObstacles, Rect, Vec2, nearest_free_point};

/// How much further the target must be along the other axis before the
/// primary axis changes from the previous step's expansion axis (m).
pub const AXIS_HYSTERESIS: f64 = 0.1;

/// Smallest outward move of a side that counts as an expansion (m).
pub const MIN_EXPANSION: f64 = 1e-6;

/// The `side_room` flights with the route planner use (m, step 3).
pub const SIDE_ROOM: f64 = 0.15;

/// Which axis the rectangle was expanded along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expansion {
    None,
    X,
    Y,
}

/// The operating region for both per-axis MPCs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatingRectangle {
    /// After the expansion.
    pub rect: Rect,
    /// From eq. 2-5 alone, before the expansion.
    pub initial: Rect,
    pub expansion: Expansion,
    /// Position setpoint for the MPCs, inside `rect`.
    pub setpoint: Vec2,
}

/// Builds [`OperatingRectangle`]s inside an arena.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrthogonalConvexifier {
    arena: Rect,
    side_room: f64,
}

impl OrthogonalConvexifier {
    /// `arena` is the flyable area (already shrunk by the margin): finite,
    /// with `min` below `max` on both axes.
    pub fn new(arena: Rect) -> Result<Self, ConfigError> {
        check(
            arena.is_valid() && arena.min.x < arena.max.x && arena.min.y < arena.max.y,
            "OrthogonalConvexifier.arena",
            "finite corners with min below max on both axes",
        )?;
        Ok(OrthogonalConvexifier {
            arena,
            side_room: 0.0,
        })
    }

    /// Move a side out when the target lies within `side_room` of it inside
    /// the rectangle (step 3); 0, the default, is the paper's rule. A value
    /// that is not finite or is negative counts as 0.
    pub fn with_side_room(mut self, side_room: f64) -> Self {
        self.side_room = if side_room.is_finite() && side_room > 0.0 {
            side_room
        } else {
            0.0
        };
        self
    }

    /// The flyable area.
    pub fn arena(&self) -> Rect {
        self.arena
    }

    /// The operating rectangle for a vehicle at `position` heading for
    /// `target`, among inflated axis-aligned `obstacles`.
    pub fn region(&self, position: Vec2, target: Vec2, obstacles: &[Rect]) -> OperatingRectangle {
        self.region_after(position, target, obstacles, Expansion::None)
    }

    /// As [`Self::region`], given the previous step's expansion: its axis
    /// stays primary until the other axis's distance to the target exceeds
    /// it by [`AXIS_HYSTERESIS`] (step 3).
    pub fn region_after(
        &self,
        position: Vec2,
        target: Vec2,
        obstacles: &[Rect],
        previous: Expansion,
    ) -> OperatingRectangle {
        let r = self.reference_point(position, obstacles);
        if obstacles.any_contains(r, 0.0) {
            // No free point: hold still (step 2).
            let here = Rect::new(r, r);
            return OperatingRectangle {
                rect: here,
                initial: here,
                expansion: Expansion::None,
                setpoint: r,
            };
        }
        let initial = self.initial(r, obstacles);
        let (dx, dy) = ((target.x - r.x).abs(), (target.y - r.y).abs());
        let primary = match previous {
            Expansion::X if dy <= dx + AXIS_HYSTERESIS => 0,
            Expansion::Y if dx <= dy + AXIS_HYSTERESIS => 1,
            _ if dy > dx => 1,
            _ => 0,
        };
        let mut rect = initial;
        let mut expansion = Expansion::None;
        let axes = [primary, 1 - primary];
        let towards = axes.into_iter().find_map(|axis| {
            let t = target.get(axis);
            let outward = if t > initial.max_along(axis) {
                true
            } else if t < initial.min_along(axis) {
                false
            } else {
                return None;
            };
            Some(axis).zip(self.push_side(&initial, axis, outward, obstacles))
        });
        let beside = || {
            // The sides within `side_room` of the target, nearest first.
            let t = target;
            let mut sides = [
                (initial.max.x - t.x, 0, true),
                (t.x - initial.min.x, 0, false),
                (initial.max.y - t.y, 1, true),
                (t.y - initial.min.y, 1, false),
            ];
            sides.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            sides
                .into_iter()
                .filter(|(gap, _, _)| *gap >= 0.0 && *gap < self.side_room)
                .find_map(|(_, axis, outward)| {
                    Some(axis).zip(self.push_side(&initial, axis, outward, obstacles))
                })
        };
        if let Some((axis, expanded)) = towards.or_else(beside) {
            rect = expanded;
            expansion = if axis == 0 {
                Expansion::X
            } else {
                Expansion::Y
            };
        }
        OperatingRectangle {
            rect,
            initial,
            expansion,
            setpoint: rect.nearest_point(target),
        }
    }

    /// `position`, or the nearest point in the arena outside every
    /// obstacle (step 2 above). Eq. 2-5 from a point in the arena that no
    /// obstacle strictly contains give `min <= r <= max` on both axes.
    fn reference_point(&self, position: Vec2, obstacles: &[Rect]) -> Vec2 {
        let r = self.arena.nearest_point(position);
        if !obstacles.any_contains(r, 0.0) {
            return r;
        }
        nearest_free_point(position, self.arena, obstacles, 0.0).unwrap_or(r)
    }

    /// Eq. 2-5 from reference point `r`.
    fn initial(&self, r: Vec2, obstacles: &[Rect]) -> Rect {
        let mut rect = self.arena;
        for o in obstacles {
            for axis in 0..2 {
                let ra = r.get(axis);
                if o.min_along(axis) >= ra {
                    rect.max
                        .set(axis, rect.max.get(axis).min(o.min_along(axis)));
                }
                if o.max_along(axis) <= ra {
                    rect.min
                        .set(axis, rect.min.get(axis).max(o.max_along(axis)));
                }
            }
        }
        rect
    }

    /// `rect` with its upper (`outward`) or lower side along `axis` moved
    /// out as far as the obstacles and the arena allow, or `None` when it
    /// cannot move by more than [`MIN_EXPANSION`].
    fn push_side(
        &self,
        rect: &Rect,
        axis: usize,
        outward: bool,
        obstacles: &[Rect],
    ) -> Option<Rect> {
        let other = 1 - axis;
        let (lo_o, hi_o) = (rect.min_along(other), rect.max_along(other));
        let overlaps_other = |o: &&Rect| o.min_along(other) < hi_o && o.max_along(other) > lo_o;
        let mut out = *rect;
        if outward {
            let side = rect.max_along(axis);
            let mut limit = self.arena.max_along(axis);
            for o in obstacles.iter().filter(overlaps_other) {
                if o.min_along(axis) >= side - MIN_EXPANSION {
                    limit = limit.min(o.min_along(axis));
                }
            }
            if limit <= side + MIN_EXPANSION {
                return None;
            }
            out.max.set(axis, limit);
        } else {
            let side = rect.min_along(axis);
            let mut limit = self.arena.min_along(axis);
            for o in obstacles.iter().filter(overlaps_other) {
                if o.max_along(axis) <= side + MIN_EXPANSION {
                    limit = limit.max(o.max_along(axis));
                }
            }
            if limit >= side - MIN_EXPANSION {
                return None;
            }
            out.min.set(axis, limit);
        }
        Some(out)
    }
}
