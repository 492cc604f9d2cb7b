//! The Riccati recursion on dense loop kernels (`describe/kernel.rs`), for
//! models whose `P A` is dense and large (`solver/dense.rs` decides): the
//! same steps in the same order of operations as `riccati.rs` and
//! `reference/riccati.rs`, with every product that has P, A or the gains in
//! it run as a loop over the workspace, and only the small `Re = L D L'`
//! and its solves with one vector unrolled. `P_k` is stored whole (both
//! triangles, the upper one copied from the lower), so `P x` may read it by
//! columns, contiguous in the output.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::describe::ir::*;
use crate::describe::kernel::{self, Ix, Mat};
use crate::describe::linalg::{self, SymMat};
use crate::describe::trace::{Stage, Sym};

use super::super::dense::each_lower;
use super::super::{CONST_A, CONST_B, Desc, pos};

const HERE: StageIndex = StageIndex::Fixed(0);

impl Desc<'_> {
    /// `P_k` (whole, row-major) at stage index `idx`.
    fn p_whole(&self, idx: StageIndex) -> Mat {
        Mat::rows(self.a.ric_p, idx, 0, self.nx)
    }

    /// `P_T = Qt_T` stored whole: both triangles.
    pub(super) fn store_p_whole(&mut self, idx: StageIndex, phi: &SymMat) {
        let nx = self.nx;
        for i in 0..nx {
            for j in 0..=i {
                self.t.store(self.a.ric_p, idx, i * nx + j, phi[i][j]);
                self.t.store(self.a.ric_p, idx, j * nx + i, phi[i][j]);
            }
        }
    }

    /// Backward step k on kernels (`riccati_backward`'s steps).
    pub(super) fn riccati_backward_dense(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, nu) = (self.nx, self.nu);
        let (a, b) = (Mat::constant(CONST_A), Mat::constant(CONST_B));
        let ka = (
            self.k.c, self.k.g, self.k.pb, self.k.re, self.k.h, self.k.pa, self.k.y, self.k.wy,
        );
        let (kc, kg, kpb, kre, kh, kpa, ky, kwy) = ka;
        let (kl, kinvd, kdyh, kgram, kydy, kag) = (
            self.k.l,
            self.k.invd,
            self.k.dyh,
            self.k.gram,
            self.k.ydy,
            self.k.ag,
        );
        let (phi, rtd) = self.stage_system(st);
        let live = self.live(k);
        let at = |c: usize| pos(&live, c);
        let p_next = self.p_whole(st.at(1));
        // c_k = -r_p,k; g = P c + p (P symmetric and whole: P' reads the
        // same numbers, contiguous in the output)
        let c: Vec<Sym> = (0..nx)
            .map(|i| {
                let r = self.t.load(self.a.rp, st.here(), i);
                self.t.neg(r)
            })
            .collect();
        self.store_vector(kc, &c);
        kernel::gemm(
            &mut self.t,
            Mat::vector(kg, HERE, 0),
            p_next.t(),
            Mat::vector(kc, HERE, 0),
            (nx, nx, 1),
            false,
        );
        let pv = self.load_vec(self.a.ric_pv, st.at(1), nx);
        let g: Vec<Sym> = (0..nx)
            .map(|i| {
                let pc = self.t.load(kg, HERE, i);
                self.t.add(pc, pv[i])
            })
            .collect();
        self.store_vector(kg, &g);
        // P B; Re = Rt + B'(P B) (lower); h = rt + B' g
        let pb = Mat::rows(kpb, HERE, 0, nu);
        kernel::gemm(&mut self.t, pb, p_next, b, (nx, nx, nu), false);
        kernel::gemm(
            &mut self.t,
            Mat::rows(kre, HERE, 0, nu),
            b.t(),
            pb,
            (nu, nx, nu),
            true,
        );
        let mut re = linalg::zeros(nu, nu);
        for i in 0..nu {
            for j in 0..=i {
                let q = self.t.load(kre, HERE, i * nu + j);
                re[i][j] = self.t.add(phi[at(nx + i)][at(nx + j)], q);
            }
        }
        kernel::gemm(
            &mut self.t,
            Mat::vector(kh, HERE, 0),
            b.t(),
            Mat::vector(kg, HERE, 0),
            (nu, nx, 1),
            false,
        );
        let h: Vec<Sym> = (0..nu)
            .map(|i| {
                let q = self.t.load(kh, HERE, i);
                self.t.add(rtd[nx + i], q)
            })
            .collect();
        let (l, invd, dyh, kk) = self.riccati_feed_forward(st, &re, &h);
        let (btpi, pi) = self.riccati_terminal_rows(st, &l, &invd, &c, &kk);
        if k == 0 {
            return;
        }
        // H = St + B'(P A), Y = L^-1 H, K = -Re^-1 H = -L'^-1 (D^-1 Y)
        let pa = Mat::rows(kpa, HERE, 0, nx);
        kernel::gemm(&mut self.t, pa, p_next, a, (nx, nx, nx), false);
        let y = Mat::rows(ky, HERE, 0, nx);
        kernel::gemm(&mut self.t, y, b.t(), pa, (nu, nx, nx), false);
        for i in 0..nu {
            for j in 0..nx {
                let s = phi[at(nx + i)][at(j)];
                if !s.is_zero() {
                    let q = self.t.load(ky, HERE, i * nx + j);
                    let v = self.t.add(s, q);
                    self.t.store(ky, HERE, i * nx + j, v);
                }
            }
        }
        for i in 0..nu {
            for j in 0..i {
                self.t.store(kl, HERE, i * nu + j, l[i][j]);
            }
        }
        self.store_vector(kinvd, &invd);
        let lm = Mat::rows(kl, HERE, 0, nu);
        kernel::solve_lower(&mut self.t, lm, y, nu, nx);
        let wy = Mat::rows(kwy, HERE, 0, nx);
        let inv_d = Mat::vector(kinvd, HERE, 0);
        kernel::each_element(&mut self.t, nu, nx, false, |t, i, j| {
            let w = inv_d.load(t, i, Ix::At(0));
            let v = y.load(t, i, j);
            let s = t.mul(w, v);
            wy.store(t, i, j, s);
        });
        let gain = Mat::rows(self.a.ric_k, st.here(), 0, nx);
        kernel::each_element(&mut self.t, nu, nx, false, |t, i, j| {
            let v = wy.load(t, i, j);
            gain.store(t, i, j, v);
        });
        kernel::solve_upper(&mut self.t, lm, gain, nu, nx);
        kernel::each_element(&mut self.t, nu, nx, false, |t, i, j| {
            let v = gain.load(t, i, j);
            let n = t.neg(v);
            gain.store(t, i, j, n);
        });
        // P_k = Qt + A'(P A) - Y' D^-1 Y (lower, then copied to the upper)
        let pk = self.p_whole(st.here());
        kernel::gemm(&mut self.t, pk, a.t(), pa, (nx, nx, nx), true);
        for i in 0..nx {
            for j in 0..=i {
                let s = phi[at(i)][at(j)];
                if !s.is_zero() {
                    let q = self.t.load(self.a.ric_p, st.here(), i * nx + j);
                    let v = self.t.add(s, q);
                    self.t.store(self.a.ric_p, st.here(), i * nx + j, v);
                }
            }
        }
        let gram = Mat::rows(kgram, HERE, 0, nx);
        kernel::gemm(&mut self.t, gram, y.t(), wy, (nx, nu, nx), true);
        each_lower(&mut self.t, nx, |t, i, j| {
            let q = pk.load(t, i, j);
            let g = gram.load(t, i, j);
            let v = t.sub(q, g);
            pk.store(t, i, j, v);
            pk.store(t, j, i, v);
        });
        // p_k = qt + A' g - Y' D^-1 L^-1 h
        self.store_vector(kdyh, &dyh);
        kernel::gemm(
            &mut self.t,
            Mat::vector(kydy, HERE, 0),
            y.t(),
            Mat::vector(kdyh, HERE, 0),
            (nx, nu, 1),
            false,
        );
        kernel::gemm(
            &mut self.t,
            Mat::vector(kag, HERE, 0),
            a.t(),
            Mat::vector(kg, HERE, 0),
            (nx, nx, 1),
            false,
        );
        for i in 0..nx {
            let q = self.t.load(kag, HERE, i);
            let s = self.t.add(rtd[i], q);
            let d = self.t.load(kydy, HERE, i);
            let v = self.t.sub(s, d);
            self.t.store(self.a.ric_pv, st.here(), i, v);
        }
        if self.nf > 0 {
            let gain = self.load_gain(st);
            self.riccati_pi_update(st, &gain, &pi, &btpi);
        }
    }

    /// The gains `K_k` of stage `st` as symbols.
    fn load_gain(&mut self, st: Stage) -> SymMat {
        let (nx, nu) = (self.nx, self.nu);
        (0..nu)
            .map(|i| {
                (0..nx)
                    .map(|j| self.t.load(self.a.ric_k, st.here(), i * nx + j))
                    .collect()
            })
            .collect()
    }

    /// Forward step k on kernels (`riccati_forward`'s steps).
    pub(super) fn riccati_forward_dense(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, nu, nf) = (self.nx, self.nu, self.nf);
        let (a, b) = (Mat::constant(CONST_A), Mat::constant(CONST_B));
        let (kdu, kax, kbu, kpn) = (self.k.du, self.k.ax, self.k.bu, self.k.pn);
        let dx_here = Mat::vector(self.a.dx, st.here(), 0);
        let kk = self.load_vec(self.a.ric_kk, st.here(), nu);
        let (lambda, z) = self.terminal_feed(st);
        // du = K dx + kk (+ Z lambda)
        if k >= 1 {
            kernel::gemm(
                &mut self.t,
                Mat::vector(kdu, HERE, 0),
                Mat::rows(self.a.ric_k, st.here(), 0, nx),
                dx_here,
                (nu, nx, 1),
                false,
            );
        }
        let du: Vec<Sym> = (0..nu)
            .map(|i| {
                let fb = if k >= 1 {
                    let kdx = self.t.load(kdu, HERE, i);
                    self.t.add(kdx, kk[i])
                } else {
                    kk[i]
                };
                let ff = self.t.dot(&z[i], &lambda);
                self.t.add(fb, ff)
            })
            .collect();
        for (j, &v) in du.iter().enumerate() {
            self.t.store(self.a.ddu, st.here(), j, v);
        }
        // dx(k+1) = A dx + B du - r_p,k
        if k >= 1 {
            kernel::gemm(
                &mut self.t,
                Mat::vector(kax, HERE, 0),
                a,
                dx_here,
                (nx, nx, 1),
                false,
            );
        }
        kernel::gemm(
            &mut self.t,
            Mat::vector(kbu, HERE, 0),
            b,
            Mat::vector(self.a.ddu, st.here(), 0),
            (nx, nu, 1),
            false,
        );
        let next: Vec<Sym> = (0..nx)
            .map(|i| {
                let ax = if k >= 1 {
                    self.t.load(kax, HERE, i)
                } else {
                    Sym::ZERO
                };
                let bu = self.t.load(kbu, HERE, i);
                let s = self.t.add(ax, bu);
                let r = self.t.load(self.a.rp, st.here(), i);
                self.t.sub(s, r)
            })
            .collect();
        for (i, &v) in next.iter().enumerate() {
            self.t.store(self.a.dx, st.at(1), i, v);
        }
        // dnu_k = -(P_(k+1) dx(k+1) + p_(k+1) (+ Pi_(k+1) lambda))
        let p_next = self.p_whole(st.at(1));
        kernel::gemm(
            &mut self.t,
            Mat::vector(kpn, HERE, 0),
            p_next.t(),
            Mat::vector(self.a.dx, st.at(1), 0),
            (nx, nx, 1),
            false,
        );
        let pv = self.load_vec(self.a.ric_pv, st.at(1), nx);
        let pi = match self.a.ric_pi {
            Some(api) => self.load_dense(api, st.at(1), nx, nf),
            None => vec![Vec::new(); nx],
        };
        for i in 0..nx {
            let pdx = self.t.load(kpn, HERE, i);
            let s = self.t.add(pdx, pv[i]);
            let pl = self.t.dot(&pi[i], &lambda);
            let s = self.t.add(s, pl);
            let v = self.t.neg(s);
            self.t.store(self.a.dnu, st.here(), i, v);
        }
        let dx: Vec<Sym> = if k >= 1 {
            self.load_vec(self.a.dx, st.here(), nx)
        } else {
            vec![Sym::ZERO; nx]
        };
        let mut dz = vec![Sym::ZERO; nx + nu];
        for c in self.live(k) {
            dz[c] = if c < nx { dx[c] } else { du[c - nx] };
        }
        let ctd = self.c_transpose(k, st, self.a.dnu, self.a.dnuf);
        self.step_tail(st, &dz, &ctd);
    }
}
