//! The status of a solve, measured at the returned point: the residual is
//! formed again from (z, s, nu) (not carried from the line search), the
//! primal and dual parts summed on their own, the hard rows' largest
//! violation, and whether the solution is finite.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::describe::ir::*;
use crate::describe::trace::{CondKind, Stage, Sym, Tracer};

use super::Desc;
use super::residual::ResidualAt;
use crate::spec::problem::StatusCode;

impl Desc<'_> {
    pub(super) fn finish_fn(&mut self) -> Function {
        let th = self.horizon;
        self.reset_point_sums();
        self.per_stage(
            "the residual measured at the returned point",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.point_residual(st, ResidualAt::Returned),
        );
        self.t.set_scalar(self.s.fin, Sym::ZERO);
        self.per_stage(
            "0 * v summed over the solution: NaN iff some v is not finite",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.finite_stage(st),
        );
        let s = &self.s;
        let (rd2, rp2, primal, dual, finite) = (s.rd2, s.rp2, s.primal, s.dual, s.finite);
        self.t.block(
            "status: residual norms measured at the returned point, and finiteness",
            |t| {
                let p = t.load_scalar(rp2);
                let d = t.load_scalar(rd2);
                let pn = t.sqrt(p);
                let dn = t.sqrt(d);
                t.set_scalar(primal, pn);
                t.set_scalar(dual, dn);
                t.set_scalar(finite, Sym::ZERO);
            },
        );
        let fin = self.s.fin;
        self.t.if_then(
            |t| (t.load_scalar(fin), CondKind::Le, Sym::ZERO),
            |t| t.set_scalar(finite, Sym::ONE),
            |_| {},
        );
        self.status_code();
        Function {
            name: "finish".into(),
            doc: "The status of a solve: residual norms at the returned point and whether it is finite.".into(),
            body: self.t.take_body(),
            public: true,
        }
    }

    /// The status code: each test in rising order of seriousness overrides
    /// the one before (see `StatusCode`); after `Stalled` or `NotFinite` the
    /// warm start is forgotten, so the next solve starts cold.
    fn status_code(&mut self) {
        let s = &self.s;
        let (code, res2, start2, rp2, moved, finite, warm, broken, floor2) = (
            s.code, s.res2, s.start2, s.rp2, s.moved, s.finite, s.warm, s.broken, s.floor2,
        );
        let tol = self.p.settings.primal_tolerance;
        let precision = self.options.precision.unwrap_or(self.p.settings.precision);
        let floor = precision.primal_floor();
        let set = |t: &mut Tracer, c: StatusCode| t.set_scalar(code, Sym::C(c as u8 as f64));
        self.t
            .comment("the status code, the most serious that applies");
        set(&mut self.t, StatusCode::Ok);
        self.t.if_then(
            |t| {
                // tol^2 + floor^2 * sum_i s_i^2: the tolerance, or the rounding
                // of the point's rows if that is larger (Precision::primal_floor)
                let scale2 = t.load_scalar(floor2);
                let limit = t.fma(Sym::C(tol * tol), scale2, Sym::C(floor * floor));
                (t.load_scalar(rp2), CondKind::Gt, limit)
            },
            |t| set(t, StatusCode::PrimalResidual),
            |_| {},
        );
        self.t.if_then(
            |t| (t.load_scalar(res2), CondKind::Gt, t.load_scalar(start2)),
            |t| set(t, StatusCode::ResidualGrew),
            |_| {},
        );
        self.t.if_then(
            |t| (t.load_scalar(moved), CondKind::Lt, Sym::C(0.5)),
            |t| set(t, StatusCode::Stalled),
            |_| {},
        );
        self.t.if_then(
            |t| (t.load_scalar(broken), CondKind::Gt, Sym::C(tol)),
            |t| set(t, StatusCode::HardRowBroken),
            |_| {},
        );
        // finite: the solution (z, s, nu) and both residual norms
        self.t.if_then(
            |t| {
                let a = t.load_scalar(res2);
                let b = t.load_scalar(start2);
                let za = t.mul_unfolded(a, Sym::ZERO);
                let zb = t.mul_unfolded(b, Sym::ZERO);
                let z = t.add(za, zb);
                let f = t.load_scalar(finite);
                let nf = t.sub(Sym::ONE, f);
                (t.add(z, nf), CondKind::Le, Sym::ZERO)
            },
            |_| {},
            |t| set(t, StatusCode::NotFinite),
        );
        if let Some(warm) = warm {
            self.t.if_then(
                |t| (t.load_scalar(code), CondKind::Gt, Sym::C(2.5)),
                |t| {
                    t.comment(
                        "stalled, a hard row broken or not finite: the next solve starts cold",
                    );
                    t.set_scalar(warm, Sym::ZERO);
                },
                |_| {},
            );
        }
    }

    pub(super) fn finite_stage(&mut self, st: Stage) {
        let k = st.representative();
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let mut acc = self.t.load_scalar(self.s.fin);
        let mut add0 = |t: &mut Tracer, v: Sym| {
            // 0 * v is 0 for finite v and NaN otherwise; NaN survives the sum.
            if let Sym::T(_) = v {
                let z0 = t.mul_unfolded(v, Sym::ZERO);
                acc = t.add(acc, z0);
            }
        };
        for c in self.live(k) {
            add0(&mut self.t, z[c]);
        }
        if k < self.horizon {
            for i in 0..self.nx {
                let v = self.t.load(self.a.nu, st.here(), i);
                add0(&mut self.t, v);
            }
        }
        if let Some(s) = self.a.s {
            let count = self.rows[k].iter().filter(|r| r.soft.is_some()).count();
            for i in 0..count {
                let v = self.t.load(s, st.here(), i);
                add0(&mut self.t, v);
            }
        }
        self.t.set_scalar(self.s.fin, acc);
    }
}
