//! The Newton step through the Schur complement `Y = C Phi^-1 C'` (Wang and
//! Boyd; docs/method.md section 2): per stage `Phi_k = L D L'` and the stage's
//! pieces of Y, the block `L D L'` of Y forward over the dynamics blocks
//! (the terminal rows last, paper appendix A), back substitution for dnu,
//! then `dz = -Phi^-1 (rt_d + C' dnu)`.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::describe::ir::*;
use crate::describe::linalg::{self, SymMat, packed, packed_strict};
use crate::describe::trace::{Stage, Sym};

use super::super::{Desc, Singular, SingularCause, store_packed};
use crate::algorithm::PIVOT_CANCELLATION;
use crate::spec::problem::ModelMatrix;

/// The block of Phi on the variables with no row (their diagonal entry is
/// a constant: weights only) is constant, and Phi is singular when it is
/// (a vector on those variables alone meets no barrier term). Its `L D L'`
/// in f64 with relative pivot tolerance [`PIVOT_CANCELLATION`] finds a
/// rank-deficient weight, such as a full `cost.q` of rank 3 on 5 states,
/// that the symbolic pivots miss when their rounding lands positive or
/// when a variable with a row comes first. Returns the position (in
/// `phi`) of the first zero pivot.
fn singular_free_block(phi: &SymMat) -> Option<usize> {
    let constant = |s: Sym| match s {
        Sym::C(c) => Some(c),
        _ => None,
    };
    let free: Vec<usize> = (0..phi.len())
        .filter(|&i| constant(phi[i][i]).is_some())
        .collect();
    let n = free.len();
    let mut l = vec![vec![0.0; n]; n];
    let mut d = vec![0.0; n];
    for j in 0..n {
        let entry = |i: usize| constant(phi[free[i]][free[j]]);
        let diagonal = entry(j)?;
        d[j] = diagonal - (0..j).map(|k| l[j][k] * l[j][k] * d[k]).sum::<f64>();
        if d[j].is_nan() || d[j] <= PIVOT_CANCELLATION * diagonal.abs() {
            return Some(free[j]);
        }
        for i in j + 1..n {
            let mij = entry(i)?;
            l[i][j] = (mij - (0..j).map(|k| l[i][k] * l[j][k] * d[k]).sum::<f64>()) / d[j];
        }
    }
    None
}

impl Desc<'_> {
    /// Stage k's pieces for the Schur complement at the current point:
    /// Phi_k = L D L' (of the stage system), and Phi_k^-1 applied to the
    /// stage's columns of C' and to rt_d.
    pub(in crate::describe::solver) fn prepare_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, th) = (self.nx, self.horizon);
        let (phi, rtd) = self.stage_system(st);
        let live = self.live(k);
        let m = live.len();
        let (l, invd) = linalg::ldl(&mut self.t, &phi, self.s.factored);
        let singular_free = singular_free_block(&phi);
        for (ii, d) in invd.iter().enumerate() {
            let zero_pivot = matches!(d, Sym::C(c) if !(c.is_finite() && *c > 0.0));
            if singular_free == Some(ii) || zero_pivot {
                let c = live[ii];
                let variable = if c < nx {
                    self.p.state_names[c].clone()
                } else {
                    self.p.input_names[c - nx].clone()
                };
                self.singular.push(Singular {
                    variable,
                    stage: k,
                    factorization: crate::spec::problem::Factorization::Schur,
                    // A pivot can also cancel to an exact zero in a
                    // rank-deficient weight; only a zero diagonal means
                    // the variable has no cost and no row at all.
                    cause: if matches!(phi[ii][ii], Sym::C(c) if c == 0.0) {
                        SingularCause::NoCostNoRow
                    } else {
                        SingularCause::SingularWeights
                    },
                });
            }
        }
        for ii in 0..m {
            self.t.store(self.a.phi_invd, st.here(), live[ii], invd[ii]);
            for jj in 0..ii {
                self.t.store(
                    self.a.phi_l,
                    st.here(),
                    packed_strict(live[ii], live[jj]),
                    l[ii][jj],
                );
            }
        }
        // Pieces of Y: U = L^-1 E', W = L^-1 D', F = L^-1 EF'
        let a = self.model_mat(ModelMatrix::A, st, 0);
        let b = self.model_mat(ModelMatrix::B, st, 0);
        // E' = [-A(k) -B(k)]': a run-time entry is negated here (exact).
        let et: Option<SymMat> = (k < th).then(|| {
            live.iter()
                .map(|&c| {
                    (0..nx)
                        .map(|j| {
                            let e = if c < nx { a[j][c] } else { b[j][c - nx] };
                            match e {
                                Sym::C(v) => Sym::C(-v),
                                other => self.t.neg(other),
                            }
                        })
                        .collect()
                })
                .collect()
        });
        let dt: Option<SymMat> = (k >= 1).then(|| {
            live.iter()
                .map(|&c| {
                    (0..nx)
                        .map(|j| if c == j { Sym::ONE } else { Sym::ZERO })
                        .collect()
                })
                .collect()
        });
        let ft: Option<SymMat> = (k == th && self.nf > 0).then(|| {
            live.iter()
                .map(|&c| {
                    self.p
                        .terminal
                        .iter()
                        .map(|term| if term.state == c { Sym::ONE } else { Sym::ZERO })
                        .collect()
                })
                .collect()
        });
        let u = et
            .as_ref()
            .map(|e| linalg::solve_lower_cols(&mut self.t, &l, e));
        let wm = dt
            .as_ref()
            .map(|d| linalg::solve_lower_cols(&mut self.t, &l, d));
        let fm = ft
            .as_ref()
            .map(|f| linalg::solve_lower_cols(&mut self.t, &l, f));
        // v = Phi^-1 rt_d, and y = L^-1 rt_d for the products below
        let rtd_live: Vec<Sym> = live.iter().map(|&c| rtd[c]).collect();
        let y = linalg::solve_lower(&mut self.t, &l, &rtd_live);
        let dy = linalg::scale(&mut self.t, &invd, &y);
        if let Some(u) = &u {
            let see = linalg::weighted_gram(&mut self.t, u, &invd, u, true);
            store_packed(&mut self.t, self.a.yee, st, &see);
            // E v = U' D^-1 L^-1 rt_d
            let ev = linalg::mat_t_vec(&mut self.t, u, &dy);
            for (i, v) in ev.into_iter().enumerate() {
                self.t.store(self.a.ev, st.here(), i, v);
            }
        }
        if let Some(wm) = &wm {
            let sdd = linalg::weighted_gram(&mut self.t, wm, &invd, wm, true);
            store_packed(&mut self.t, self.a.ydd, st, &sdd);
            let dv = linalg::mat_t_vec(&mut self.t, wm, &dy);
            for (i, v) in dv.into_iter().enumerate() {
                self.t.store(self.a.dv, st.here(), i, v);
            }
            if let Some(u) = &u {
                let sde = linalg::weighted_gram(&mut self.t, wm, &invd, u, false);
                for i in 0..nx {
                    for j in 0..nx {
                        self.t.store(self.a.yde, st.here(), i * nx + j, sde[i][j]);
                    }
                }
            }
            if let Some(fm) = &fm {
                let sdf = linalg::weighted_gram(&mut self.t, wm, &invd, fm, false);
                for i in 0..nx {
                    for j in 0..self.nf {
                        self.t.store(
                            self.a.ydf.expect("terminal"),
                            StageIndex::Fixed(0),
                            i * self.nf + j,
                            sdf[i][j],
                        );
                    }
                }
                let sff = linalg::weighted_gram(&mut self.t, fm, &invd, fm, true);
                for i in 0..self.nf {
                    for j in 0..=i {
                        self.t.store(
                            self.a.yff.expect("terminal"),
                            StageIndex::Fixed(0),
                            packed(i, j),
                            sff[i][j],
                        );
                    }
                }
                let fv = linalg::mat_t_vec(&mut self.t, fm, &dy);
                for (i, v) in fv.into_iter().enumerate() {
                    self.t
                        .store(self.a.fv.expect("terminal"), StageIndex::Fixed(0), i, v);
                }
            }
        }
    }

    /// Factor Schur block `yjj - X' diag(invd_prev) X` and solve; store into the given arrays.
    #[allow(clippy::too_many_arguments)]
    pub(in crate::describe::solver) fn factor_block(
        &mut self,
        yjj: SymMat,
        beta: Vec<Sym>,
        prev: Option<(SymMat, Vec<Sym>, Vec<Sym>, SymMat)>,
        out_l: ArrayId,
        out_invd: ArrayId,
        out_hat: ArrayId,
        out_g: Option<ArrayId>,
        idx: StageIndex,
    ) {
        let n = yjj.len();
        let mut schur = yjj;
        let mut rhs = beta;
        if let Some((l_prev, invd_prev, yhat_prev, y_off)) = prev {
            // X = L_prev^-1 Y(prev, this)  (this is G')
            let x = linalg::solve_lower_cols(&mut self.t, &l_prev, &y_off);
            if let Some(g) = out_g {
                let cols = x[0].len();
                for i in 0..x.len() {
                    for j in 0..cols {
                        self.t.store(g, idx, i * cols + j, x[i][j]);
                    }
                }
            }
            let gram = linalg::weighted_gram(&mut self.t, &x, &invd_prev, &x, true);
            for i in 0..n {
                for j in 0..=i {
                    schur[i][j] = self.t.sub(schur[i][j], gram[i][j]);
                }
            }
            let gy = linalg::mat_t_vec(&mut self.t, &x, &yhat_prev);
            for i in 0..n {
                rhs[i] = self.t.sub(rhs[i], gy[i]);
            }
        }
        let (l, invd) = linalg::ldl(&mut self.t, &schur, self.s.factored);
        for i in 0..n {
            self.t.store(out_invd, idx, i, invd[i]);
            for j in 0..i {
                self.t.store(out_l, idx, packed_strict(i, j), l[i][j]);
            }
        }
        let y = linalg::solve_lower(&mut self.t, &l, &rhs);
        let yhat = linalg::scale(&mut self.t, &invd, &y);
        for (i, v) in yhat.into_iter().enumerate() {
            self.t.store(out_hat, idx, i, v);
        }
    }

    pub(in crate::describe::solver) fn factor_y(&mut self, st: Stage) {
        let j = st.representative();
        let nx = self.nx;
        // Y(j,j) = E_j Phi_j^-1 E_j' + D_(j+1) Phi_(j+1)^-1 D_(j+1)'
        let yee = self.load_packed(self.a.yee, st.here(), nx);
        let ydd = self.load_packed(self.a.ydd, st.at(1), nx);
        let mut yjj = linalg::zeros(nx, nx);
        for i in 0..nx {
            for c in 0..nx {
                yjj[i][c] = self.t.add(yee[i][c], ydd[i][c]);
            }
        }
        // beta_j = r_p,j - E_j v_j - D_(j+1) v_(j+1)
        let mut beta = Vec::with_capacity(nx);
        for i in 0..nx {
            let rp = self.t.load(self.a.rp, st.here(), i);
            let ev = self.t.load(self.a.ev, st.here(), i);
            let dv = self.t.load(self.a.dv, st.at(1), i);
            let b1 = self.t.sub(rp, ev);
            beta.push(self.t.sub(b1, dv));
        }
        let prev = (j >= 1).then(|| {
            let l_prev = self.load_strict(self.a.yl, st.at(-1), nx);
            let invd_prev = self.load_vec(self.a.yinvd, st.at(-1), nx);
            let yhat_prev = self.load_vec(self.a.yhat, st.at(-1), nx);
            let mut y_off = linalg::zeros(nx, nx);
            for (i, row) in y_off.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self.t.load(self.a.yde, st.here(), i * nx + c);
                }
            }
            (l_prev, invd_prev, yhat_prev, y_off)
        });
        let (yl, yinvd, yhat, g) = (self.a.yl, self.a.yinvd, self.a.yhat, self.a.g);
        self.factor_block(yjj, beta, prev, yl, yinvd, yhat, Some(g), st.here());
    }

    pub(in crate::describe::solver) fn factor_y_terminal(&mut self) {
        let (nx, nf, th) = (self.nx, self.nf, self.horizon);
        let f0 = StageIndex::Fixed(0);
        let last = StageIndex::Fixed(th - 1);
        let (ydf, yff, fv, rpf) = (
            self.a.ydf.expect("t"),
            self.a.yff.expect("t"),
            self.a.fv.expect("t"),
            self.a.rpf.expect("t"),
        );
        let (gf, ylf, yinvdf, yhatf) = (
            self.a.gf.expect("t"),
            self.a.ylf.expect("t"),
            self.a.yinvdf.expect("t"),
            self.a.yhatf.expect("t"),
        );
        let mut body = |d: &mut Self| {
            let yffm = d.load_packed(yff, f0, nf);
            let mut beta = Vec::new();
            for i in 0..nf {
                let r = d.t.load(rpf, f0, i);
                let v = d.t.load(fv, f0, i);
                beta.push(d.t.sub(r, v));
            }
            let l_prev = d.load_strict(d.a.yl, last, nx);
            let invd_prev = d.load_vec(d.a.yinvd, last, nx);
            let yhat_prev = d.load_vec(d.a.yhat, last, nx);
            let mut y_off = linalg::zeros(nx, nf);
            for (i, row) in y_off.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = d.t.load(ydf, f0, i * nf + c);
                }
            }
            d.factor_block(
                yffm,
                beta,
                Some((l_prev, invd_prev, yhat_prev, y_off)),
                ylf,
                yinvdf,
                yhatf,
                Some(gf),
                f0,
            );
        };
        self.scoped(
            "terminal block of Y (paper appendix A): G_F, L_F D_F L_F', forward solve",
            &mut body,
        );
    }

    pub(in crate::describe::solver) fn back_terminal(&mut self) {
        let nf = self.nf;
        let f0 = StageIndex::Fixed(0);
        let (ylf, yhatf, dnuf) = (
            self.a.ylf.expect("t"),
            self.a.yhatf.expect("t"),
            self.a.dnuf.expect("t"),
        );
        self.scoped("terminal multipliers: L_F' dnu_F = y-hat_F", &mut |d| {
            let l = d.load_strict(ylf, f0, nf);
            let yh = d.load_vec(yhatf, f0, nf);
            let x = linalg::solve_upper(&mut d.t, &l, &yh);
            for (i, v) in x.into_iter().enumerate() {
                d.t.store(dnuf, f0, i, v);
            }
        });
    }

    pub(in crate::describe::solver) fn back_y(&mut self, st: Stage) {
        let j = st.representative();
        let (nx, nf, th) = (self.nx, self.nf, self.horizon);
        let l = self.load_strict(self.a.yl, st.here(), nx);
        let invd = self.load_vec(self.a.yinvd, st.here(), nx);
        let mut rhs = self.load_vec(self.a.yhat, st.here(), nx);
        // subtract D_j^-1 G_(j+1)' x_(j+1)
        let next: Option<(SymMat, Vec<Sym>)> = if j + 1 < th {
            let mut x = linalg::zeros(nx, nx);
            for (i, row) in x.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self.t.load(self.a.g, st.at(1), i * nx + c);
                }
            }
            Some((x, self.load_vec(self.a.dnu, st.at(1), nx)))
        } else if nf > 0 {
            let mut x = linalg::zeros(nx, nf);
            for (i, row) in x.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self
                        .t
                        .load(self.a.gf.expect("t"), StageIndex::Fixed(0), i * nf + c);
                }
            }
            Some((
                x,
                self.load_vec(self.a.dnuf.expect("t"), StageIndex::Fixed(0), nf),
            ))
        } else {
            None
        };
        if let Some((x, dn)) = next {
            let gx = linalg::mat_vec(&mut self.t, &x, &dn);
            for i in 0..nx {
                let s = self.t.mul(invd[i], gx[i]);
                rhs[i] = self.t.sub(rhs[i], s);
            }
        }
        let sol = linalg::solve_upper(&mut self.t, &l, &rhs);
        for (i, v) in sol.into_iter().enumerate() {
            self.t.store(self.a.dnu, st.here(), i, v);
        }
    }

    /// Stage k's step: `dz = -Phi_k^-1 (rt_d + C' dnu)` through the stored
    /// `L D L'`, then the shared rest of the step.
    pub(in crate::describe::solver) fn step_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, nu) = (self.nx, self.nu);
        let n = nx + nu;
        let live = self.live(k);
        let m = live.len();
        let ctd = self.c_transpose(k, st, self.a.dnu, self.a.dnuf);
        let mut rhs = Vec::with_capacity(m);
        for &c in &live {
            let r = self.t.load(self.a.rtd, st.here(), c);
            rhs.push(self.t.add(r, ctd[c]));
        }
        let mut l = linalg::zeros(m, m);
        let mut invd = Vec::with_capacity(m);
        for ii in 0..m {
            invd.push(self.t.load(self.a.phi_invd, st.here(), live[ii]));
            for jj in 0..ii {
                l[ii][jj] = self
                    .t
                    .load(self.a.phi_l, st.here(), packed_strict(live[ii], live[jj]));
            }
        }
        let y = linalg::solve_lower(&mut self.t, &l, &rhs);
        let dy = linalg::scale(&mut self.t, &invd, &y);
        let x = linalg::solve_upper(&mut self.t, &l, &dy);
        let mut dz = vec![Sym::ZERO; n];
        for (ii, &c) in live.iter().enumerate() {
            dz[c] = self.t.neg(x[ii]);
        }
        self.store_z(st, k, self.a.dx, self.a.ddu, &dz);
        self.step_tail(st, &dz, &ctd);
    }

    /// The Schur step: the forward sweep (stage k+1's pieces of Y next to
    /// block k of Y's factorisation), the terminal block, back substitution
    /// for dnu, then each stage's dz and the rest of its step.
    pub(in crate::describe::solver) fn schur_step(&mut self) {
        let th = self.horizon;
        let nf = self.nf;
        // The forward sweep is one loop: stage k+1's pieces of Y are formed
        // next to the step k of the block factorisation that needs them.
        self.per_stage(
            "soft rows eliminated, Phi_k = L D L', the stage's pieces of Y and beta",
            0..1,
            Self::stage_sig,
            false,
            &mut |d, st| d.prepare_stage(st),
        );
        self.per_stage(
            "stage k+1: soft rows eliminated, Phi = L D L', its pieces of Y and beta; then block k of Y's L D L' and the forward solve",
            0..th,
            Self::pair_sig,
            false,
            &mut |d, st| {
                d.prepare_stage(st.shifted(1));
                d.factor_y(st);
            },
        );
        if nf > 0 {
            self.factor_y_terminal();
            self.back_terminal();
        }
        self.per_stage(
            "back substitution for dnu",
            0..th,
            Self::pair_sig,
            true,
            &mut |d, st| d.back_y(st),
        );
        self.t.set_scalar(self.s.gamma, Sym::ZERO);
        self.per_stage(
            "Newton step dz = -Phi^-1 (rt_d + C' dnu), ds, and the step bound",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.step_stage(st),
        );
    }
}
