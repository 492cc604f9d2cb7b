//! The update: move to the accepted trial point (z, s, nu by the step), and
//! carry its residual (the last trial's) as the residual of the new point.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::describe::ir::*;
use crate::describe::trace::{Stage, Sym};

use super::Desc;

impl Desc<'_> {
    /// Move to the accepted trial point: z, s, nu by the step, the trial's
    /// residual pieces become the current ones, r_p scales by (1 - step).
    pub(super) fn accept_step(&mut self) {
        let th = self.horizon;
        self.per_stage(
            "move to the trial point",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.update_stage(st),
        );
        let (step, n2, res2, rp2) = (self.s.step, self.s.n2, self.s.res2, self.s.rp2);
        self.t.set_scalar(self.s.moved, Sym::ONE);
        self.t.block("residual norms at the new point", |t| {
            let s = t.load_scalar(step);
            let f = t.sub(Sym::ONE, s);
            let f2 = t.mul(f, f);
            let r = t.load_scalar(rp2);
            let rn = t.mul(f2, r);
            t.set_scalar(rp2, rn);
            let n = t.load_scalar(n2);
            t.set_scalar(res2, n);
        });
    }

    pub(super) fn update_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, th) = (self.nx, self.horizon);
        let step = self.t.load_scalar(self.s.step);
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let dz = self.load_z(st, k, self.a.dx, self.a.ddu);
        let mut nz = z.clone();
        for c in self.live(k) {
            nz[c] = self.t.fma(z[c], step, dz[c]);
        }
        self.store_z(st, k, self.a.x, self.a.du, &nz);
        let soft = self.rows[k].iter().filter(|r| r.soft.is_some()).count();
        if let (Some(s), Some(ds)) = (self.a.s, self.a.ds) {
            for i in 0..soft {
                let v = self.t.load(s, st.here(), i);
                let d = self.t.load(ds, st.here(), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(s, st.here(), i, nv);
            }
        }
        if k < th {
            for i in 0..nx {
                let v = self.t.load(self.a.nu, st.here(), i);
                let d = self.t.load(self.a.dnu, st.here(), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(self.a.nu, st.here(), i, nv);
            }
        } else if let (Some(nuf), Some(dnuf)) = (self.a.nuf, self.a.dnuf) {
            for i in 0..self.nf {
                let v = self.t.load(nuf, StageIndex::Fixed(0), i);
                let d = self.t.load(dnuf, StageIndex::Fixed(0), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(nuf, StageIndex::Fixed(0), i, nv);
            }
        }
        // the trial's residual pieces become the current ones
        let copy = |d: &mut Self, from: Option<ArrayId>, to: Option<ArrayId>, cols: &[usize]| {
            if let (Some(f), Some(t)) = (from, to) {
                for &c in cols {
                    let v = d.t.load(f, st.here(), c);
                    d.t.store(t, st.here(), c, v);
                }
            }
        };
        let rows: Vec<usize> = (0..self.rows[k].len()).collect();
        let live = self.live(k);
        let a = &self.a;
        let pairs = [
            (a.t_try, a.t_row, rows),
            (Some(a.rlin_try), Some(a.rlin), live),
        ];
        for (f, t, cols) in pairs {
            copy(self, f, t, &cols);
        }
        // r_p at the new point: (1 - step) r_p
        let one_minus = self.t.sub(Sym::ONE, step);
        if k < th {
            for i in 0..nx {
                let r = self.t.load(self.a.rp, st.here(), i);
                let v = self.t.mul(one_minus, r);
                self.t.store(self.a.rp, st.here(), i, v);
            }
        } else if let Some(rpf) = self.a.rpf {
            for i in 0..self.nf {
                let r = self.t.load(rpf, StageIndex::Fixed(0), i);
                let v = self.t.mul(one_minus, r);
                self.t.store(rpf, StageIndex::Fixed(0), i, v);
            }
        }
    }
}
