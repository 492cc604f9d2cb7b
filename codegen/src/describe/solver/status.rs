//! The status of a solve: residual norms at the returned point and whether
//! the solution is finite.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::describe::ir::*;
use crate::describe::trace::{CondKind, Stage, Sym, Tracer};

use super::Desc;

impl Desc<'_> {
    pub(super) fn finish_fn(&mut self) -> Function {
        let th = self.horizon;
        self.t.set_scalar(self.s.fin, Sym::ZERO);
        self.per_stage(
            "0 * v summed over the solution: NaN iff some v is not finite",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.finite_stage(st),
        );
        let s = &self.s;
        let (res2, rp2, primal, dual, fin, finite) =
            (s.res2, s.rp2, s.primal, s.dual, s.fin, s.finite);
        self.t.block("status: residual norms at the returned point (kept from its line search) and finiteness", |t| {
            let r = t.load_scalar(res2);
            let p = t.load_scalar(rp2);
            let d = t.sub(r, p);
            let d0 = t.max(d, Sym::ZERO);
            let pn = t.sqrt(p);
            let dn = t.sqrt(d0);
            t.set_scalar(primal, pn);
            t.set_scalar(dual, dn);
            t.set_scalar(finite, Sym::ZERO);
        });
        self.t.if_then(
            |t| (t.load_scalar(fin), CondKind::Le, Sym::ZERO),
            |t| t.set_scalar(finite, Sym::ONE),
            |_| {},
        );
        Function {
            name: "finish".into(),
            doc: "The status of a solve: residual norms at the returned point and whether it is finite.".into(),
            body: self.t.take_body(),
            public: true,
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
