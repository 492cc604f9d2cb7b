//! One Newton iteration of the reference, in the order of operations the
//! solver description uses (`describe/solver.rs`), written densely over
//! nalgebra with plain loops:
//!
//! - the residual of a point is formed once and carried: along the line
//!   search `t + step dt`, `s + step ds`, `r_lin + step d_lin` (with
//!   `r_lin = 2Hz + g + C'nu`, whose change along the step is formed once per
//!   iteration) and `(1 - step) r_p` (after a full step `C dz = -r_p`);
//! - Phi and Y are factored as `L D L'` (no square roots), Y's pieces as
//!   `U' D^-1 U` with `U = L^-1 E'`, the block factorisation of Y as in
//!   [`super`]'s module docs;
//! - phase 1 of the line search tests `step * gamma < 1` with
//!   `gamma = max(0, max_i -dt_i/t_i, max_i -ds_i/s_i)` (`t + step dt > 0`
//!   for every row), phase 2 compares squared norms.
//!
//! Every sum runs in index order from 0, so a term the generated code leaves
//! out (a structural zero) changes nothing here either: the two agree to the
//! rounding of the few operations whose order differs, which matters because
//! the multipliers inherit Y's conditioning (barrier curvatures up to 1e6).

// Index loops read as the formulas they implement.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};

use super::ReferenceSolver;
use crate::algorithm::FRACTION_TO_BOUNDARY;
use crate::instance::params::StructuredQp;
use crate::spec::problem::Factorization;

/// The residual at the current point, as the next iteration reads it.
#[derive(Debug, Clone)]
pub(super) struct Point {
    /// Per stage: `2 H z + g + C' nu`.
    rlin: Vec<DVector<f64>>,
    /// Per stage: `r_d`.
    rd: Vec<DVector<f64>>,
    /// Per stage, per row: `t` and `1 / t`.
    t: Vec<Vec<f64>>,
    inv_t: Vec<Vec<f64>>,
    /// Per soft row (numbered as the slacks): `r_s` and `1 / s`.
    rs: DVector<f64>,
    inv_s: DVector<f64>,
    /// `r_p`: the dynamics blocks, then the terminal rows.
    pub rp: DVector<f64>,
    /// `||r_p||^2` and `||(r_d, r_s, r_p)||^2`.
    pub rp2: f64,
    pub res2: f64,
    /// `||(r_d, r_s)||^2`, summed on its own (formed from the point only;
    /// 0 in a trial point of the line search).
    pub rd2: f64,
    /// `max(0, max over the hard rows of -t_i)`: how far the point breaks a
    /// hard row (formed from the point only).
    pub broken: f64,
    /// `sum_i s_i^2` over the primal rows, `s_i` the sum of the magnitudes
    /// of row i's terms: the scale of r_p's rounding
    /// ([`Precision::primal_floor`](crate::spec::problem::Precision::primal_floor)).
    pub scale2: f64,
}

/// `(|a| + |b| + ...)^2`, the magnitudes as the generated code forms them.
fn rounding_scale2(terms: &[f64]) -> f64 {
    let sum = terms
        .iter()
        .fold(0.0, |sum, &v| sum + super::max_as_emitted(v, -v));
    sum * sum
}

impl Point {
    /// A point to fill stage by stage: `stages` stages, `soft` soft rows.
    fn empty(stages: usize, soft: usize, rp: DVector<f64>, rp2: f64) -> Point {
        Point {
            rlin: Vec::with_capacity(stages),
            rd: Vec::with_capacity(stages),
            t: Vec::with_capacity(stages),
            inv_t: Vec::with_capacity(stages),
            rs: DVector::zeros(soft),
            inv_s: DVector::zeros(soft),
            rp,
            rp2,
            res2: 0.0,
            rd2: 0.0,
            broken: 0.0,
            scale2: 0.0,
        }
    }

    /// `||(r_d, r_s, r_p)||`.
    pub fn norm(&self) -> f64 {
        self.res2.sqrt()
    }

    /// `(||r_p||, ||(r_d, r_s)||)` of a point formed from (z, s, nu)
    /// (each summed on its own: no cancellation).
    pub fn norms(&self) -> (f64, f64) {
        (self.rp2.sqrt(), self.rd2.sqrt())
    }
}

/// What the line search chose.
pub(super) struct Search {
    pub step: f64,
    /// A phase hit its bound.
    pub capped: bool,
    /// Phase 1's shrinks were not enough: the fraction-to-the-boundary step.
    pub to_boundary: bool,
    /// The residual at the step (None when nothing moves).
    pub trial: Option<Point>,
}

/// A Newton direction and what the line search reads of it.
pub(super) struct Step {
    pub dz: DVector<f64>,
    pub ds: DVector<f64>,
    pub dnu: DVector<f64>,
    /// Per stage: `2 H dz + C' dnu`, the change of `r_lin` along the step.
    dlin: Vec<DVector<f64>>,
    /// Per stage, per row: `dt`.
    dt: Vec<Vec<f64>>,
    /// The step is strictly feasible iff `step * gamma < 1`.
    pub gamma: f64,
}

/// `sum_i a_i b_i`, in index order from 0.
pub(super) fn dot(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64>) -> f64 {
    a.zip(b).fold(0.0, |acc, (x, y)| acc + x * y)
}

/// The residual of one row at `t` (and `s` when soft): adds `kappa/t a` to
/// `rd`, returns `(1/t, r_s and 1/s when soft)`.
struct RowResidual {
    inv_t: f64,
    soft: Option<(f64, f64)>,
}

impl ReferenceSolver {
    /// Row i of stage k: its terms `(local index, coefficient)` in the order
    /// the spec lists them.
    pub(super) fn terms<'a>(
        &'a self,
        qp: &'a StructuredQp,
        k: usize,
        i: usize,
    ) -> impl Iterator<Item = (usize, f64)> + 'a {
        let a = &qp.stages[k].rows[i].a;
        self.term_order[k][i].iter().map(move |&l| (l, a[l]))
    }

    /// `a_i' v` for row i of stage k, summed in the spec's order of its terms.
    pub(super) fn row_dot(&self, qp: &StructuredQp, k: usize, i: usize, v: &[f64]) -> f64 {
        self.terms(qp, k, i).fold(0.0, |acc, (l, a)| acc + a * v[l])
    }

    /// `2 H_k v (+ g_k)`.
    fn two_h(&self, qp: &StructuredQp, k: usize, v: &[f64], with_g: bool) -> DVector<f64> {
        let stage = &qp.stages[k];
        let n = v.len();
        DVector::from_fn(n, |l, _| {
            let acc = dot((0..n).map(|j| 2.0 * stage.h[(l, j)]), v.iter().copied());
            if with_g && self.problem.tracking && k >= 1 && l < self.problem.nx() {
                acc + stage.g[l]
            } else {
                acc
            }
        })
    }

    /// `(C' m)_k` for multipliers `m` (dynamics blocks, then terminal rows).
    fn c_transpose(&self, qp: &StructuredQp, k: usize, m: &DVector<f64>) -> DVector<f64> {
        let (nx, nu, th) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        let mut out = DVector::zeros(self.sizes[k]);
        if k >= 1 {
            for i in 0..nx {
                out[i] = m[(k - 1) * nx + i];
            }
        }
        if k < th {
            let (a, b) = (&qp.a[k], &qp.b[k]);
            let mk = m.rows(k * nx, nx);
            if k >= 1 {
                for j in 0..nx {
                    out[j] -= dot((0..nx).map(|i| a[(i, j)]), mk.iter().copied());
                }
            }
            let du = if k >= 1 { nx } else { 0 };
            for j in 0..nu {
                out[du + j] -= dot((0..nx).map(|i| b[(i, j)]), mk.iter().copied());
            }
        } else {
            for (r, term) in self.problem.terminal.iter().enumerate() {
                out[term.state] += m[th * nx + r];
            }
        }
        out
    }

    /// Row i of stage k at margin `t` (and slack `s`): `r_d += kappa/t a`.
    fn row_residual(
        &self,
        qp: &StructuredQp,
        k: usize,
        i: usize,
        t: f64,
        s: Option<f64>,
        rd: &mut DVector<f64>,
    ) -> RowResidual {
        let kappa = self.kappa;
        let inv_t = 1.0 / t;
        let kinv = kappa * inv_t;
        for (l, a) in self.terms(qp, k, i) {
            rd[l] += kinv * a;
        }
        let soft = qp.stages[k].rows[i].soft.zip(s).map(|(soft, s)| {
            // r_s = rho1 + 2 rho2 s - kappa/t - kappa/s
            let inv_s = 1.0 / s;
            let rs = ((soft.rho1 + (2.0 * soft.rho2) * s) - kinv) - kappa * inv_s;
            (rs, inv_s)
        });
        RowResidual { inv_t, soft }
    }

    /// Stage k's dual and slack residuals from `r_lin` and each row's margin
    /// `t` (and slack): appended to `p`; returns their sum of squares.
    fn push_stage(
        &self,
        qp: &StructuredQp,
        k: usize,
        rlin: DVector<f64>,
        margins: Vec<(f64, Option<f64>)>,
        p: &mut Point,
    ) -> f64 {
        let mut rd = rlin.clone();
        let mut sq = 0.0;
        let mut inv_t = Vec::with_capacity(margins.len());
        for (i, &(t, s)) in margins.iter().enumerate() {
            let r = self.row_residual(qp, k, i, t, s, &mut rd);
            if let (Some(j), Some((rs, inv_s))) = (self.slack_of[k][i], r.soft) {
                sq += rs * rs;
                p.rs[j] = rs;
                p.inv_s[j] = inv_s;
            }
            inv_t.push(r.inv_t);
        }
        for l in 0..rd.len() {
            sq += rd[l] * rd[l];
        }
        p.rlin.push(rlin);
        p.rd.push(rd);
        p.t.push(margins.into_iter().map(|(t, _)| t).collect());
        p.inv_t.push(inv_t);
        sq
    }

    /// The residual at the current point, formed from (z, s, nu).
    pub(super) fn point(&self, qp: &StructuredQp) -> Point {
        let (nx, th) = (self.problem.nx(), self.problem.horizon);
        let ns = self.s.len();
        let mut p = Point::empty(th + 1, ns, DVector::zeros(self.nu.len()), 0.0);
        for k in 0..=th {
            let zk: Vec<f64> = self
                .z
                .rows(self.offsets[k], self.sizes[k])
                .iter()
                .copied()
                .collect();
            let rlin = self.two_h(qp, k, &zk, true) + self.c_transpose(qp, k, &self.nu);
            let margins = (0..qp.stages[k].rows.len())
                .map(|i| {
                    let az = self.row_dot(qp, k, i, &zk);
                    let rhs = qp.stages[k].rows[i].rhs;
                    match self.slack_of[k][i].map(|j| self.s[j]) {
                        Some(s) => ((rhs + s) - az, Some(s)),
                        None => (rhs - az, None),
                    }
                })
                .collect::<Vec<_>>();
            for (i, &(t, _)) in margins.iter().enumerate() {
                if self.hard[k][i] {
                    p.broken = super::max_as_emitted(p.broken, -t);
                }
            }
            let sq = self.push_stage(qp, k, rlin, margins, &mut p);
            p.rd2 += sq;
            // r_p of block k: x(k+1) - A x(k) - B du(k) - w (x(0) = x0)
            let mut sq_primal = 0.0;
            if k < th {
                let (a, b) = (&qp.a[k], &qp.b[k]);
                let xk: Vec<f64> = if k == 0 {
                    qp.x0.iter().copied().collect()
                } else {
                    zk[..nx].to_vec()
                };
                let du = &zk[if k == 0 { 0 } else { nx }..];
                let next = self.z.rows(self.offsets[k + 1], nx);
                for i in 0..nx {
                    let ax = dot((0..nx).map(|j| a[(i, j)]), xk.iter().copied());
                    let bu = dot((0..du.len()).map(|j| b[(i, j)]), du.iter().copied());
                    let r = ((next[i] - ax) - bu) - qp.w[i];
                    sq_primal += r * r;
                    p.rp[k * nx + i] = r;
                    p.scale2 += rounding_scale2(&[next[i], ax, bu, qp.w[i]]);
                }
            } else {
                for (row, term) in self.problem.terminal.iter().enumerate() {
                    let r = zk[term.state] - term.value;
                    sq_primal += r * r;
                    p.scale2 += rounding_scale2(&[zk[term.state], term.value]);
                    p.rp[th * nx + row] = r;
                }
            }
            p.res2 = (p.res2 + sq) + sq_primal;
            p.rp2 += sq_primal;
        }
        p
    }

    /// The residual at `step` along `dir` from `p`, from the carried pieces.
    fn trial(&self, qp: &StructuredQp, p: &Point, dir: &Step, step: f64) -> Point {
        let th = self.problem.horizon;
        let one_minus = 1.0 - step;
        let rp2 = (one_minus * one_minus) * p.rp2;
        let mut q = Point::empty(th + 1, p.rs.len(), &p.rp * one_minus, rp2);
        q.res2 = rp2;
        for k in 0..=th {
            let rlin = DVector::from_fn(self.sizes[k], |l, _| p.rlin[k][l] + step * dir.dlin[k][l]);
            let margins = (0..qp.stages[k].rows.len())
                .map(|i| {
                    let t = p.t[k][i] + step * dir.dt[k][i];
                    (t, self.slack_of[k][i].map(|j| self.s[j] + step * dir.ds[j]))
                })
                .collect();
            q.res2 += self.push_stage(qp, k, rlin, margins, &mut q);
        }
        q
    }

    /// The Newton direction at `p` (section 3 of docs/method.md): soft slacks
    /// eliminated per row into each stage's Phi_k and rt_d, the step
    /// `(dz, dnu)` by the problem's factorisation (Schur complement `Y` or a
    /// Riccati recursion), then ds and the step bound. `None` when a pivot is
    /// not positive (or not finite).
    pub(super) fn step_at(&self, qp: &StructuredQp, p: &Point) -> Option<Step> {
        let systems = self.stage_systems(qp, p);
        let (dz, dnu) = match self.settings.factorization {
            Factorization::Riccati => self.riccati_direction(qp, p, &systems)?,
            // `auto` is resolved when the solver is built (`resolved`).
            Factorization::Schur | Factorization::Auto => self.schur_direction(qp, p, &systems)?,
        };
        Some(self.step_tail(qp, p, &systems, dz, dnu))
    }

    /// Per stage: Phi_k (lower triangle) and rt_d with the soft slacks
    /// eliminated (section 3 of docs/method.md).
    fn stage_systems(&self, qp: &StructuredQp, p: &Point) -> Vec<StageSystem> {
        let kappa = self.kappa;
        let mut systems = Vec::with_capacity(qp.stages.len());
        for (k, stage) in qp.stages.iter().enumerate() {
            let n = self.sizes[k];
            let mut rtd = p.rd[k].clone();
            let mut phi = DMatrix::from_fn(n, n, |i, j| 2.0 * stage.h[(i, j)]);
            let mut h_row = vec![0.0; stage.rows.len()];
            let mut inv_hss = vec![0.0; stage.rows.len()];
            for (i, row) in stage.rows.iter().enumerate() {
                let inv_t = p.inv_t[k][i];
                let h = (kappa * inv_t) * inv_t;
                let weight = match (self.slack_of[k][i], row.soft) {
                    (Some(j), Some(soft)) => {
                        // H_ss = 2 rho2 + h + kappa / s^2
                        let inv_s = p.inv_s[j];
                        let hss = ((2.0 * soft.rho2) + h) + (kappa * inv_s) * inv_s;
                        let ih = 1.0 / hss;
                        h_row[i] = h;
                        inv_hss[i] = ih;
                        let h_over = h * ih;
                        let corr = h_over * p.rs[j];
                        for (l, a) in self.terms(qp, k, i) {
                            rtd[l] += corr * a;
                        }
                        h - h_over * h
                    }
                    _ => h,
                };
                let terms: Vec<(usize, f64)> = self.terms(qp, k, i).collect();
                for &(li, ai) in &terms {
                    let wa = weight * ai;
                    for &(lj, aj) in &terms {
                        if lj <= li {
                            phi[(li, lj)] += wa * aj;
                        }
                    }
                }
            }
            systems.push(StageSystem {
                rtd,
                phi,
                h_row,
                inv_hss,
            });
        }
        systems
    }

    /// `(dz, dnu)` through the Schur complement: Phi_k = L D L' per stage,
    /// Y's block L D L' with the terminal block last, back substitution for
    /// dnu, then `dz = -Phi^-1 (rt_d + C' dnu)`.
    fn schur_direction(
        &self,
        qp: &StructuredQp,
        p: &Point,
        systems: &[StageSystem],
    ) -> Option<(DVector<f64>, DVector<f64>)> {
        let (nx, th) = (self.problem.nx(), self.problem.horizon);
        let nf = self.problem.terminal.len();
        let mut stages: Vec<(DMatrix<f64>, DVector<f64>)> = Vec::with_capacity(th + 1);
        for sys in systems {
            stages.push(ldl(&sys.phi)?);
        }

        // Y's pieces per stage: U = L^-1 E', W = L^-1 D', F = L^-1 F',
        // y = L^-1 rt_d, dy = D^-1 y.
        let mut yee = Vec::with_capacity(th);
        let mut ev = Vec::with_capacity(th);
        let mut ydd = vec![DMatrix::zeros(0, 0)];
        let mut dv = vec![DVector::zeros(0)];
        let mut yde = vec![DMatrix::zeros(0, 0)];
        let (mut ydf, mut yff, mut fv) = (
            DMatrix::zeros(nx, nf),
            DMatrix::zeros(nf, nf),
            DVector::zeros(nf),
        );
        for (k, ((l, inv_d), sys)) in stages.iter().zip(systems).enumerate() {
            let y = solve_lower(l, &sys.rtd);
            let dy = y.component_mul(inv_d);
            let u = (k < th).then(|| solve_lower_cols(l, &self.e_block(qp, k).transpose()));
            let w = (k >= 1).then(|| solve_lower_cols(l, &self.d_blocks[k - 1].transpose()));
            if let Some(u) = &u {
                yee.push(weighted_gram(u, inv_d, u));
                ev.push(tr_mul(u, &dy));
            }
            if let Some(w) = &w {
                ydd.push(weighted_gram(w, inv_d, w));
                dv.push(tr_mul(w, &dy));
                if let Some(u) = &u {
                    yde.push(weighted_gram(w, inv_d, u));
                }
                if k == th && nf > 0 {
                    let f = solve_lower_cols(l, &self.f_block.transpose());
                    ydf = weighted_gram(w, inv_d, &f);
                    yff = weighted_gram(&f, inv_d, &f);
                    fv = tr_mul(&f, &dy);
                }
            }
        }

        // Block L D L' of Y and the forward solve (terminal block last):
        // block j is Y(j,j) - G_j' D_(j-1)^-1 G_j with G_j = L_(j-1)^-1 Y(j-1,j).
        let mut blocks: Vec<YBlock> = Vec::with_capacity(th + 1);
        for j in 0..th {
            let yjj = &yee[j] + &ydd[j + 1];
            let beta = DVector::from_fn(nx, |i, _| (p.rp[j * nx + i] - ev[j][i]) - dv[j + 1][i]);
            let block = factor_block(yjj, beta, (j >= 1).then(|| (&blocks[j - 1], &yde[j])))?;
            blocks.push(block);
        }
        let terminal = if nf > 0 {
            let beta = DVector::from_fn(nf, |i, _| p.rp[th * nx + i] - fv[i]);
            Some(factor_block(yff, beta, Some((&blocks[th - 1], &ydf)))?)
        } else {
            None
        };

        // Back substitution: L_j' dnu_j = yhat_j - D_j^-1 G_(j+1) dnu_(j+1).
        let mut dnu = DVector::zeros(self.nu.len());
        if let Some(tb) = &terminal {
            dnu.rows_mut(th * nx, nf)
                .copy_from(&solve_upper(&tb.l, &tb.yhat));
        }
        for j in (0..th).rev() {
            let mut rhs = blocks[j].yhat.clone();
            let next = if j + 1 < th {
                Some((&blocks[j + 1].g, (j + 1) * nx, nx))
            } else {
                terminal.as_ref().map(|tb| (&tb.g, th * nx, nf))
            };
            if let Some((g, o, n)) = next {
                let dn = dnu.rows(o, n).into_owned();
                for i in 0..nx {
                    let gx = dot((0..n).map(|c| g[(i, c)]), dn.iter().copied());
                    rhs[i] -= blocks[j].inv_d[i] * gx;
                }
            }
            dnu.rows_mut(j * nx, nx)
                .copy_from(&solve_upper(&blocks[j].l, &rhs));
        }

        // dz = -Phi^-1 (rt_d + C' dnu)
        let mut dz = DVector::zeros(self.z.len());
        for (k, ((l, inv_d), sys)) in stages.iter().zip(systems).enumerate() {
            let rhs = &sys.rtd + self.c_transpose(qp, k, &dnu);
            let x = solve_upper(l, &solve_lower(l, &rhs).component_mul(inv_d));
            for (i, v) in x.iter().enumerate() {
                dz[self.offsets[k] + i] = -v;
            }
        }
        Some((dz, dnu))
    }

    /// What every factorisation shares once `(dz, dnu)` is known:
    /// `d_lin = 2H dz + C' dnu`, ds, dt and the step bound gamma.
    fn step_tail(
        &self,
        qp: &StructuredQp,
        p: &Point,
        systems: &[StageSystem],
        dz: DVector<f64>,
        dnu: DVector<f64>,
    ) -> Step {
        let th = self.problem.horizon;
        let mut ds = DVector::zeros(self.s.len());
        let mut dlin = Vec::with_capacity(th + 1);
        let mut dt = Vec::with_capacity(th + 1);
        let mut gamma = 0.0f64;
        for (k, sys) in systems.iter().enumerate() {
            let ctd = self.c_transpose(qp, k, &dnu);
            let dzk: Vec<f64> = dz
                .rows(self.offsets[k], self.sizes[k])
                .iter()
                .copied()
                .collect();
            dlin.push(self.two_h(qp, k, &dzk, false) + &ctd);
            let mut dtk = Vec::with_capacity(qp.stages[k].rows.len());
            for i in 0..qp.stages[k].rows.len() {
                let adz = self.row_dot(qp, k, i, &dzk);
                let d = match self.slack_of[k][i] {
                    Some(j) => {
                        // ds = -(r_s - h a'dz) / H_ss
                        ds[j] = (sys.h_row[i] * adz - p.rs[j]) * sys.inv_hss[i];
                        gamma = gamma.max(-(ds[j] * p.inv_s[j]));
                        ds[j] - adz
                    }
                    None => -adz,
                };
                gamma = gamma.max(-(d * p.inv_t[k][i]));
                dtk.push(d);
            }
            dt.push(dtk);
        }
        Step {
            dz,
            ds,
            dnu,
            dlin,
            dt,
            gamma,
        }
    }

    /// The bounded two-phase line search (module docs of [`super`]) from
    /// `p` along `dir`.
    pub(super) fn line_search(&self, qp: &StructuredQp, p: &Point, dir: &Step) -> Search {
        let (alpha, beta, m) = (
            self.settings.alpha,
            self.settings.beta,
            self.settings.max_backtracks,
        );
        let mut step = 1.0;
        let mut feasible = false;
        for _ in 0..m {
            if step * dir.gamma < 1.0 {
                feasible = true;
                break;
            }
            step *= beta;
        }
        let to_boundary = !feasible;
        if to_boundary {
            // The fraction of the way to the nearest boundary (0 when gamma
            // is infinite: nothing moves).
            step = FRACTION_TO_BOUNDARY / dir.gamma;
            if step.is_nan() || step <= 0.0 {
                return Search {
                    step: 0.0,
                    capped: true,
                    to_boundary,
                    trial: None,
                };
            }
        }
        let mut trial = self.trial(qp, p, dir, step);
        for _ in 0..m {
            let f = 1.0 - alpha * step;
            if trial.res2 <= (f * f) * p.res2 {
                return Search {
                    step,
                    capped: to_boundary,
                    to_boundary,
                    trial: Some(trial),
                };
            }
            step *= beta;
            trial = self.trial(qp, p, dir, step);
        }
        // After M shrinks the step is taken untested (capped).
        Search {
            step,
            capped: true,
            to_boundary,
            trial: Some(trial),
        }
    }
}

/// Stage k's pieces of the Newton system, soft slacks eliminated.
pub(super) struct StageSystem {
    /// Reduced dual residual rt_d.
    pub rtd: DVector<f64>,
    /// Phi_k; only its lower triangle is meaningful.
    pub phi: DMatrix<f64>,
    /// Per row (soft rows only): `h` and `1 / H_ss`.
    h_row: Vec<f64>,
    inv_hss: Vec<f64>,
}

/// One diagonal block of Y's factor.
struct YBlock {
    l: DMatrix<f64>,
    inv_d: DVector<f64>,
    /// `D^-1 L^-1 beta`: the forward-substituted right-hand side.
    yhat: DVector<f64>,
    /// `G = L_prev^-1 Y(prev, this)` (empty for the first block).
    g: DMatrix<f64>,
}

/// `yjj - G' D_prev^-1 G` factored, with the forward solve of `beta - G' yhat_prev`.
fn factor_block(
    yjj: DMatrix<f64>,
    beta: DVector<f64>,
    prev: Option<(&YBlock, &DMatrix<f64>)>,
) -> Option<YBlock> {
    let n = yjj.nrows();
    let mut schur = yjj;
    let mut rhs = beta;
    let mut g = DMatrix::zeros(0, 0);
    if let Some((pb, y_off)) = prev {
        g = solve_lower_cols(&pb.l, y_off);
        let gram = weighted_gram(&g, &pb.inv_d, &g);
        for i in 0..n {
            for j in 0..=i {
                schur[(i, j)] -= gram[(i, j)];
            }
        }
        let gy = tr_mul(&g, &pb.yhat);
        rhs -= gy;
    }
    let (l, inv_d) = ldl(&schur)?;
    let yhat = solve_lower(&l, &rhs).component_mul(&inv_d);
    Some(YBlock { l, inv_d, yhat, g })
}

/// `L D L'` of a symmetric matrix (lower triangle read): `L` unit lower and
/// `1 / D`; `None` when a pivot is not positive and finite, or its
/// reciprocal is not finite.
pub(super) fn ldl(m: &DMatrix<f64>) -> Option<(DMatrix<f64>, DVector<f64>)> {
    let n = m.nrows();
    let mut l = DMatrix::identity(n, n);
    let mut d = DVector::zeros(n);
    let mut inv_d = DVector::zeros(n);
    for j in 0..n {
        let v: Vec<f64> = (0..j).map(|k| l[(j, k)] * d[k]).collect();
        let mut dj = m[(j, j)];
        for k in 0..j {
            dj -= l[(j, k)] * v[k];
        }
        // the generated rule (`describe/linalg.rs`): 0 < d < inf and 1/d < inf
        if dj <= 0.0 || !dj.is_finite() || !(1.0 / dj).is_finite() {
            return None;
        }
        d[j] = dj;
        inv_d[j] = 1.0 / dj;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * v[k];
            }
            l[(i, j)] = s * inv_d[j];
        }
    }
    Some((l, inv_d))
}

/// `L^-1 b`, L unit lower.
pub(super) fn solve_lower(l: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let mut y = b.clone();
    for i in 0..y.len() {
        for k in 0..i {
            y[i] -= l[(i, k)] * y[k];
        }
    }
    y
}

/// `L'^-1 y`, L unit lower.
pub(super) fn solve_upper(l: &DMatrix<f64>, y: &DVector<f64>) -> DVector<f64> {
    let n = y.len();
    let mut x = y.clone();
    for i in (0..n).rev() {
        for k in i + 1..n {
            x[i] -= l[(k, i)] * x[k];
        }
    }
    x
}

/// `L^-1 P`, column by column.
pub(super) fn solve_lower_cols(l: &DMatrix<f64>, p: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = p.clone();
    for j in 0..p.ncols() {
        let col = solve_lower(l, &p.column(j).into_owned());
        out.set_column(j, &col);
    }
    out
}

/// `U' diag(w) V`, each entry a sum in row order of `U_ki (w_k V_kj)`.
pub(super) fn weighted_gram(u: &DMatrix<f64>, w: &DVector<f64>, v: &DMatrix<f64>) -> DMatrix<f64> {
    let wv = DMatrix::from_fn(v.nrows(), v.ncols(), |k, j| w[k] * v[(k, j)]);
    DMatrix::from_fn(u.ncols(), v.ncols(), |i, j| {
        dot(u.column(i).iter().copied(), wv.column(j).iter().copied())
    })
}

/// `M' x`, each entry summed in row order.
pub(super) fn tr_mul(m: &DMatrix<f64>, x: &DVector<f64>) -> DVector<f64> {
    DVector::from_fn(m.ncols(), |j, _| {
        dot(m.column(j).iter().copied(), x.iter().copied())
    })
}
