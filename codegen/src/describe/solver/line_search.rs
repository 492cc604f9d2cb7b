//! The bounded two-phase line search (Wang and Boyd's, with both loops
//! bounded by `max_backtracks`): phase 1 shrinks until the step is strictly
//! feasible, else takes a fraction of the way to the nearest boundary;
//! phase 2 shrinks until the residual norm decreases enough.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::algorithm::FRACTION_TO_BOUNDARY;
use crate::describe::ir::*;
use crate::describe::trace::{CondKind, Knowledge, Sym, Tracer};

use super::Desc;
use super::residual::ResidualAt;

impl Desc<'_> {
    pub(super) fn line_search(&mut self) {
        let s = &self.s;
        let (step, ok, gamma, capped, n2, rp2, res2, left) =
            (s.step, s.ok, s.gamma, s.capped, s.n2, s.rp2, s.res2, s.left);
        let st = &self.p.settings;
        let (beta, alpha, m) = (st.beta, st.alpha, st.max_backtracks);
        self.t.comment(format!(
            "line search, phase 1: shrink until strictly feasible (step * gamma < 1), at most {m} times; \
             then {FRACTION_TO_BOUNDARY} of the way to the nearest boundary"
        ));
        self.t.set_scalar(step, Sym::ONE);
        self.t.set_scalar(ok, Sym::ZERO);
        self.t.repeat(Count::Fixed(m), |t| {
            t.if_then(
                |t| {
                    let s = t.load_scalar(step);
                    let g = t.load_scalar(gamma);
                    (t.mul(s, g), CondKind::Lt, Sym::ONE)
                },
                |t| {
                    t.set_scalar(ok, Sym::ONE);
                    t.break_loop();
                },
                |_| {},
            );
            let s = t.load_scalar(step);
            let s2 = t.mul(s, Sym::C(beta));
            t.set_scalar(step, s2);
        });
        // Not feasible after M shrinks: the fraction of the way to the
        // nearest boundary (capped; 0 when gamma is infinite).
        self.t.if_then(
            |t| (t.load_scalar(ok), CondKind::Lt, Sym::C(0.5)),
            |t| {
                let g = t.load_scalar(gamma);
                let s = t.div(Sym::C(FRACTION_TO_BOUNDARY), g);
                t.set_scalar(step, s);
                t.set_scalar(capped, Sym::ONE);
            },
            |_| {},
        );
        self.t.comment(format!(
            "line search, phase 2: shrink until ||r|| decreases by (1 - {alpha} step), at most {m} times; \
             the residual at the last step tried is the one at the new point"
        ));
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        me.if_then(
            |t| (t.load_scalar(step), CondKind::Gt, Sym::ZERO),
            |t| {
                t.set_scalar(ok, Sym::ZERO);
                t.set_scalar(left, Sym::C(m as f64));
                t.repeat(Count::Fixed(m + 1), |t| {
                    // r_p along the step is (1 - step) r_p, since C dz = -r_p
                    let s = t.load_scalar(step);
                    let one_minus = t.sub(Sym::ONE, s);
                    let sq = t.mul(one_minus, one_minus);
                    let r = t.load_scalar(rp2);
                    let start = t.mul(sq, r);
                    t.set_scalar(n2, start);
                    std::mem::swap(t, &mut self.t);
                    let th = self.horizon;
                    self.per_stage(
                        "residual at the trial step",
                        0..th + 1,
                        Self::stage_sig,
                        false,
                        &mut |d, st| d.point_residual(st, ResidualAt::Trial),
                    );
                    std::mem::swap(t, &mut self.t);
                    // After M shrinks the step is taken untested (capped).
                    t.if_then(
                        |t| (t.load_scalar(left), CondKind::Lt, Sym::C(0.5)),
                        |t| t.break_loop(),
                        |_| {},
                    );
                    t.if_then(
                        |t| {
                            let s = t.load_scalar(step);
                            let a = t.mul(Sym::C(alpha), s);
                            let f = t.sub(Sym::ONE, a);
                            let f2 = t.mul(f, f);
                            let r = t.load_scalar(res2);
                            let bound = t.mul(f2, r);
                            (t.load_scalar(n2), CondKind::Le, bound)
                        },
                        |t| {
                            t.set_scalar(ok, Sym::ONE);
                            t.break_loop();
                        },
                        |_| {},
                    );
                    let l = t.load_scalar(left);
                    let l1 = t.sub(l, Sym::ONE);
                    t.set_scalar(left, l1);
                    let s = t.load_scalar(step);
                    let s2 = t.mul(s, Sym::C(beta));
                    t.set_scalar(step, s2);
                });
                t.if_then(
                    |t| (t.load_scalar(ok), CondKind::Lt, Sym::C(0.5)),
                    |t| t.set_scalar(capped, Sym::ONE),
                    |_| {},
                );
            },
            |_| {},
        );
        self.t = me;
    }
}
