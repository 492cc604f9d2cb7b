//! The rows a plan draws: boxes (hard, soft, one-sided, run-time),
//! polytope groups and terminal rows, each kept well-posed.

use fastmpc_codegen::spec::model::{input_rate, zero_order_hold};
use fastmpc_codegen::spec::problem::DiscreteModel;
use nalgebra::{DMatrix, DVector};
use rand::Rng;

use super::*;

impl Plan {
    pub(super) fn draw_boxes(&mut self, rng: &mut impl Rng, bounded: &mut [Vec<Bounded>]) {
        let vars = self.axis_vars();
        let comparable = self.family == Family::Comparable;
        for (v, (name, kind)) in vars.iter().enumerate() {
            if self.free_state == Some(v) {
                continue;
            }
            let p_box = match kind {
                Kind::Plant => 0.5,
                Kind::Remembered => 0.6,
                Kind::Decision => 0.7,
            };
            if !rng.random_bool(p_box) {
                continue;
            }
            let axis = self.draw_axes(rng);
            let axes: Vec<usize> = match axis {
                Some(ax) => vec![ax],
                None => (0..self.axes).collect(),
            };
            // Hard rows of a comparable spec only on inputs; runtime hard
            // boxes on decisions only there.
            let hard_allowed = !comparable || *kind != Kind::Plant;
            let choice = rng.random_range(0..10);
            let (lower, upper, soft) = if !hard_allowed || choice < 3 {
                // soft: fixed or at run time, one or both sides
                let (l, u) = soft_interval(rng);
                let runtime = rng.random_bool(0.3);
                let side = |x: f64| {
                    if runtime {
                        Bound::Runtime
                    } else {
                        Bound::Fixed(x)
                    }
                };
                let (lower, upper) = match rng.random_range(0..5) {
                    0 => (Some(side(l)), None),
                    1 => (None, Some(side(u))),
                    _ => (Some(side(l)), Some(side(u))),
                };
                (lower, upper, Some(Self::soft(rng)))
            } else if choice < 5 && (!comparable || *kind == Kind::Decision) {
                // hard at run time: a band around the start (random_params)
                let (lower, upper) = match rng.random_range(0..4) {
                    0 => (Some(Bound::Runtime), None),
                    1 => (None, Some(Bound::Runtime)),
                    _ => (Some(Bound::Runtime), Some(Bound::Runtime)),
                };
                (lower, upper, None)
            } else {
                // hard, fixed: with 0 strictly inside for comparable specs
                let (l, u) = if comparable || rng.random_bool(0.7) {
                    (-uniform(rng, 0.1, 3.0), uniform(rng, 0.1, 3.0))
                } else {
                    let l = uniform(rng, -3.0, 2.9);
                    (l, nice(l + rng.random_range(0.1..=3.0)))
                };
                let (lower, upper) = match rng.random_range(0..6) {
                    0 => (Some(Bound::Fixed(l)), None),
                    1 => (None, Some(Bound::Fixed(u))),
                    _ => (Some(Bound::Fixed(l)), Some(Bound::Fixed(u))),
                };
                (lower, upper, None)
            };
            // Outside the comparable family (where every hard box holds 0) a
            // hard box never meets another on the same variable: a run-time
            // band might miss the other's interior, and two fixed boxes drawn
            // apart need not overlap (the deliberate overlapping second box
            // is added below).
            let clash = axes.iter().any(|&ax| {
                let b = &bounded[ax][v];
                b.runtime_hard || b.hard_lower.is_some() || b.hard_upper.is_some()
            });
            if soft.is_none() && clash && !comparable {
                continue;
            }
            let mut on = vec![self.full_name(name, axis)];
            // Sometimes a list: another unboxed variable of the same kind.
            if rng.random_bool(0.2)
                && let Some((w, (other, _))) = vars.iter().enumerate().find(|(w, (_, k))| {
                    *w > v
                        && k == kind
                        && self.free_state != Some(*w)
                        && axes.iter().all(|&ax| !bounded[ax][*w].any_row)
                })
            {
                on.push(self.full_name(other, axis));
                for &ax in &axes {
                    record(&mut bounded[ax][w], lower, upper, soft);
                }
            }
            for &ax in &axes {
                record(&mut bounded[ax][v], lower, upper, soft);
            }
            self.boxes.push(BoxPlan {
                on,
                lower,
                upper,
                soft,
            });
            // Now and then a second hard box that overlaps the first.
            if let (None, Some(Bound::Fixed(l)), Some(Bound::Fixed(u))) = (soft, lower, upper)
                && !comparable
                && rng.random_bool(0.1)
            {
                let l2 = nice(l + 0.5 * (u - l) * rng.random::<f64>());
                let u2 = nice(u + rng.random::<f64>());
                if l2 < u2 && l2 < u {
                    for &ax in &axes {
                        record(
                            &mut bounded[ax][v],
                            Some(Bound::Fixed(l2)),
                            Some(Bound::Fixed(u2)),
                            None,
                        );
                    }
                    self.boxes.push(BoxPlan {
                        on: vec![self.full_name(name, axis)],
                        lower: Some(Bound::Fixed(l2)),
                        upper: Some(Bound::Fixed(u2)),
                        soft: None,
                    });
                }
            }
        }
    }

    pub(super) fn draw_polytopes(&mut self, rng: &mut impl Rng, bounded: &mut [Vec<Bounded>]) {
        if !rng.random_bool(0.3) {
            return;
        }
        let vars = self.axis_vars();
        let candidates: Vec<usize> = (0..vars.len())
            .filter(|&v| vars[v].1 != Kind::Decision && self.free_state != Some(v))
            .collect();
        if candidates.is_empty() {
            return;
        }
        for _ in 0..rng.random_range(1..=2) {
            let axis = self.draw_axes(rng);
            let count = rng.random_range(1..=candidates.len().min(3));
            let mut chosen = candidates.clone();
            shuffle(rng, &mut chosen);
            chosen.truncate(count);
            let soft = (self.family == Family::Comparable || rng.random_bool(0.6))
                .then(|| Self::soft(rng));
            for (ax, on_axis) in bounded.iter_mut().enumerate() {
                if axis.is_none_or(|a| a == ax) {
                    for &v in &chosen {
                        on_axis[v].any_row = true;
                    }
                }
            }
            self.polytopes.push(PolytopePlan {
                on: chosen
                    .iter()
                    .map(|&v| self.full_name(&vars[v].0, axis))
                    .collect(),
                rows: rng.random_range(1..=6),
                soft,
            });
        }
    }

    /// The discrete model of one axis, augmented in input-rate form.
    pub(super) fn axis_model(&self) -> DiscreteModel {
        let (a, b) = match self.dt {
            Some(dt) => zero_order_hold(&self.a, &self.b, dt),
            None => (self.a.clone(), self.b.clone()),
        };
        let model = DiscreteModel {
            c: DMatrix::zeros(0, a.ncols()),
            a,
            b,
        };
        if self.input_rate {
            input_rate(&model)
        } else {
            model
        }
    }

    pub(super) fn draw_terminal(&mut self, rng: &mut impl Rng, bounded: &[Vec<Bounded>]) {
        let many = self.edge == Some(Edge::ManyTerminalRows);
        if !many && !rng.random_bool(0.35) {
            return;
        }
        let model = self.axis_model();
        let reach = reachability(&model, self.horizon);
        let largest = (0..reach.nrows())
            .map(|i| reach.row(i).norm())
            .fold(0.0, f64::max);
        let vars = self.axis_vars();
        let mut candidates: Vec<usize> = (0..model.a.nrows())
            .filter(|&v| self.free_state != Some(v))
            .collect();
        shuffle(rng, &mut candidates);
        if !many {
            candidates.truncate(rng.random_range(1..=3));
        }
        // Per axis, the reachability rows taken (orthonormalised).
        let mut basis: Vec<Vec<DVector<f64>>> = vec![Vec::new(); self.axes];
        let comparable = self.family == Family::Comparable;
        for v in candidates {
            let axis = if many { None } else { self.draw_axes(rng) };
            let axes: Vec<usize> = match axis {
                Some(ax) => vec![ax],
                None => (0..self.axes).collect(),
            };
            let row = reach.row(v).transpose();
            let residuals: Vec<DVector<f64>> = axes
                .iter()
                .map(|&ax| {
                    let mut r = row.clone();
                    for e in &basis[ax] {
                        r -= e * e.dot(&r);
                    }
                    r
                })
                .collect();
            if residuals.iter().any(|r| r.norm() < 1e-3 * largest) || largest == 0.0 {
                continue;
            }
            // A value strictly inside every hard box on the state (0 for
            // comparable specs: there the only hard state boxes are on
            // remembered inputs, around 0).
            let (mut lo, mut hi) = (-1.0f64, 1.0f64);
            for &ax in &axes {
                let b = bounded[ax][v];
                if b.runtime_hard {
                    lo = f64::NAN; // a run-time band: no value is known to be inside
                }
                if let Some(l) = b.hard_lower {
                    lo = lo.max(l);
                }
                if let Some(u) = b.hard_upper {
                    hi = hi.min(u);
                }
            }
            if lo.is_nan() || lo >= hi {
                continue;
            }
            let value = if comparable {
                if !(lo < 0.0 && 0.0 < hi) {
                    continue;
                }
                if rng.random_bool(0.5) {
                    None
                } else {
                    Some(0.0)
                }
            } else {
                let x = nice(lo + (hi - lo) * rng.random_range(0.1..=0.9));
                if !(lo < x && x < hi) {
                    continue;
                }
                Some(x)
            };
            for (&ax, r) in axes.iter().zip(residuals) {
                let norm = r.norm();
                basis[ax].push(r / norm);
            }
            self.terminal.push(TerminalPlan {
                on: vec![self.full_name(&vars[v].0, axis)],
                value,
            });
        }
    }
}

pub(super) fn record(
    b: &mut Bounded,
    lower: Option<Bound>,
    upper: Option<Bound>,
    soft: Option<Soft>,
) {
    b.any_row = true;
    if soft.is_some() {
        return;
    }
    for (bound, is_upper) in [(lower, false), (upper, true)] {
        match bound {
            Some(Bound::Fixed(x)) if is_upper => {
                b.hard_upper = Some(b.hard_upper.map_or(x, |u| u.min(x)));
            }
            Some(Bound::Fixed(x)) => {
                b.hard_lower = Some(b.hard_lower.map_or(x, |l| l.max(x)));
            }
            Some(Bound::Runtime) => b.runtime_hard = true,
            None => {}
        }
    }
}

/// A soft box's interval: anywhere, of width 0 to 4.
pub(super) fn soft_interval(rng: &mut impl Rng) -> (f64, f64) {
    let centre = uniform(rng, -1.0, 1.0);
    let half = uniform(rng, 0.0, 2.0);
    (nice(centre - half), nice(centre + half))
}
