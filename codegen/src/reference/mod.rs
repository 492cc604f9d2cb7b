//! The reference Fast MPC solver: run-time sizes (nalgebra), dense. It is
//! the yardstick every generated solver must match to 1e-12, iteration by
//! iteration, so the algorithm is pinned down here exactly, down to the order
//! of operations (`reference/newton.rs`): the multipliers inherit the conditioning of Y
//! (barrier curvatures up to 1e6 next to 2R = 1), and two solvers that sum in
//! different orders differ in nu by up to ~1e-11. The solver description
//! (`crate::describe`) follows the same text; what it adds (sparsity,
//! constant folding with exact identities, loops, emitters) changes no
//! rounding, so the two agree bit for bit on the shipped models.
//!
//! # The algorithm (docs/method.md sections 2-3, made exact)
//!
//! Unknowns: `z` (stage blocks, see [`crate::spec::problem`]), `nu` (T*nx dynamics
//! rows, then the terminal rows), and one slack `s_i` per soft row.
//! For row i with `a_i' z <= f_i` (+ `s_i` when soft):
//! `t_i = f_i + s_i - a_i' z` (soft) or `t_i = f_i - a_i' z` (hard).
//! Slacks are numbered by stage 0..=T, and within a stage in the order of
//! [`crate::Problem::stage_rows`], counting soft rows only (the flat export,
//! [`crate::instance::export`], appends them after z in the same order).
//!
//! Objective of the barrier problem:
//! `z'Hz + g'z + sum_soft (rho1 s + rho2 s^2) - kappa sum log t - kappa sum_soft log s`,
//! subject to `C z = b` (dynamics `x(k+1) - A x(k) - B du(k) = w`, with
//! `b_0 = A x0 + w`, and `EF x(T) = eF`).
//!
//! Residuals at (z, s, nu):
//! - `r_d = 2Hz + g + kappa sum_i a_i / t_i + C' nu`
//! - `r_s,i = rho1 + 2 rho2 s_i - kappa / t_i - kappa / s_i` (soft rows)
//! - `r_p = C z - b`
//! - the residual norm is `||(r_d, r_s, r_p)||_2`.
//!
//! Newton step (soft slacks eliminated per row, section 3), with
//! `h_i = kappa / t_i^2` and, for soft rows, `H_ss,i = 2 rho2 + h_i + kappa / s_i^2`:
//! - `Phi = 2H + sum_hard h_i a_i a_i' + sum_soft (h_i - h_i^2 / H_ss,i) a_i a_i'`
//!   (block diagonal by stage);
//! - reduced dual residual `rt_d = r_d + sum_soft (h_i r_s,i / H_ss,i) a_i`;
//! - `Y = C Phi^-1 C'`, `Y dnu = r_p - C Phi^-1 rt_d` by a block `L D L'`
//!   with the terminal rows last (paper appendix A); `dz = -Phi^-1 (rt_d + C' dnu)`;
//! - `ds_i = -(r_s,i - h_i a_i' dz) / H_ss,i`.
//!
//! The blocks of `Y`, written for any Phi block (also when a row couples
//! `x(k)` and `du(k)`): dynamics block row k (0..T) touches stage k through
//! `E_k` (`[-B]` for k = 0, `[-A -B]` for 0 < k < T) and stage k+1 through
//! `D_(k+1)` (`[I 0]`, or `[I]` at stage T); the terminal rows touch stage T
//! through `F = [EF]`. Then, with `Phi_k` factored as `L_k D_k L_k'`,
//! - `Y_kk = E_k Phi_k^-1 E_k' + D_(k+1) Phi_(k+1)^-1 D_(k+1)'`,
//! - `Y_k,k+1 = D_(k+1) Phi_(k+1)^-1 E_(k+1)'`,
//! - `YFC = D_T Phi_T^-1 F'` (block row T-1, terminal column), `YFF = F Phi_T^-1 F'`
//!
//! (Wang and Boyd's `B Rt^-1 B' + Qt^-1`, `-Qt^-1 A'` when Phi has no cross
//! terms), each formed as `U' D_k^-1 V` with `U = L_k^-1 E_k'` (and so on).
//! Block `L D L'` of Y (the block form of the paper's block Cholesky, no
//! square roots): block 0 factors `Y_00`; for k = 1..T-1,
//! `G_k = L_(k-1)^-1 Y_(k-1,k)` and block k factors
//! `Y_kk - G_k' D_(k-1)^-1 G_k`; the terminal block factors
//! `YFF - G_F' D_(T-1)^-1 G_F` with `G_F = L_(T-1)^-1 YFC`. Forward
//! substitution block by block (the terminal block last), then back
//! substitution in reverse, `L_k' dnu_k = yhat_k - D_k^-1 G_(k+1) dnu_(k+1)`.
//!
//! Line search, both phases bounded by `max_backtracks` (M), `step = 1`:
//! 1. feasibility: with `gamma = max(0, max_i -dt_i / t_i, max_soft -ds_i / s_i)`
//!    (`t_i + step dt_i > 0` and `s_i + step ds_i > 0` iff `step gamma < 1`):
//!    `for j in 0..M { if step gamma < 1 { ok; break } step *= beta }`; if
//!    not ok, `step = FRACTION_TO_BOUNDARY / gamma` (0.99 of the way to the
//!    nearest boundary) and the iteration is capped. Without this, a start
//!    far outside the soft rows found no feasible step in M shrinks and the
//!    solve returned its start;
//! 2. decrease (only when step > 0): `for j in 0..M { if ||r(z + step dz,
//!    s + step ds, nu + step dnu)||^2 <= (1 - alpha step)^2 ||r(z, s, nu)||^2 { ok;
//!    break } step *= beta }`, the residual along the step formed from the
//!    carried pieces (`reference/newton.rs`); if not ok, the iteration is capped, and the
//!    step the loop leaves (beta^M times the step phase 2 started from; never
//!    tested itself, still feasible when the current point is) is taken anyway.
//!
//! Then `z += step dz`, `s += step ds`, `nu += step dnu`, and the residual of
//! the last step tried is the residual of the new point. A Phi block or a
//! block of `Y` with a pivot that is not positive gives no direction: the
//! iteration is capped with `step = 0`.
//!
//! Start of a solve ([`ReferenceSolver::start`]):
//! - cold (first solve, after `reset`, or warm start off): `du = 0`,
//!   `x(k+1) = A x(k) + w` from x0, `nu = 0`;
//! - warm: shift by one stage: `du(k) <- du(k+1)`, `x(k) <- x(k+1)`,
//!   `du(T-1) <- 0`, `x(T) <- A x(T) + B 0 + w` (the old x(T) rolled on);
//!   dynamics blocks of nu shift the same way (the last block is kept),
//!   terminal nu is kept;
//! - pull inside (both cases): for each stage and each variable with hard
//!   box rows (single-term rows with coefficient +-1), with `l` the largest
//!   lower and `u` the smallest upper bound: `m = 0.01 (u - l)` when both
//!   exist, else `m = 0.01 max(1, |bound|)`; clip the variable to
//!   `[l + m, u - m]` (only the sides that exist; nothing when `u - l <= 0`);
//! - phase 1 (both cases, `reference/phase1.rs`'s module doc): per stage,
//!   [`PHASE1_SWEEPS`] sweeps of projections onto the hard rows that are not
//!   boxes and that the point breaks or touches, each sweep followed by the
//!   boxes' clip again;
//! - slacks: `s_i = max(a_i' z - f_i, 0) + SLACK_MARGIN` for every soft row.
//!
//! A solve is `start`, then `iterations` Newton iterations, then the status,
//! measured at the final point (the residual formed again from (z, s, nu),
//! not carried from the last line search): `||r_p||` and `||(r_d, r_s)||`
//! each summed on its own, the largest violation of a hard row, whether any
//! line search was capped, `gap_bound = kappa * p` (p =
//! [`crate::Problem::barrier_terms`]), whether z, s and nu are all finite,
//! and the residual norm at the start.
//!
//! # What the start cannot repair
//!
//! Phase 1 reaches the interior of the hard rows of each stage when it is
//! not thin (alternating projections converge to the common interior of
//! convex sets); it does not make the dynamics hold. A stage whose hard rows
//! have no common interior (rows that cross, a region that leaves no room
//! inside a hard box, a hard box with `u - l <= 0`), or one phase 1 does not get inside
//! in its sweeps, leaves the start outside the barrier's domain; the status
//! then measures the broken row at the returned point and says
//! [`StatusCode::HardRowBroken`]. A QP whose stages each have an interior
//! but whose dynamics cannot keep to them all (a region the vehicle is
//! already outside of at stage 1, a speed it cannot shed in time) is met as
//! a primal residual that does not fall: `PrimalResidual` after a long
//! solve, never `Ok`. Constraints
//! that can be violated at the start (obstacle faces, an operating region
//! the vehicle may be outside of) should still be soft: their slack is
//! raised at the start instead.
//!
//! Soft rows keep such a start inside the domain, but not necessarily in
//! easy reach: from a start far outside them (metres outside the operating
//! band, well over the speed limit) the slack initialisation leaves `t_i` at
//! `SLACK_MARGIN`, the Newton step wants to cross that boundary many times
//! over, and phase 1's `max_backtracks` shrinks (down to `beta^(M-1)`, 0.047
//! for the defaults) are not enough. The fraction-to-the-boundary step then
//! moves the point anyway (capped): on the axis model 2.5 m outside a 1 m
//! band the steps are 0.003 to 0.2, the residual falls from 1.47e4 to 1.13e4
//! in 6 iterations and du(0) is at the saturation towards the band from the
//! third. Warm starts near the previous solution do not meet this.
//!
//! # Convergence helper (the golden tests and the bench)
//!
//! [`converge`] is not the embedded algorithm: it follows the central path,
//! starting at kappa = [`CONVERGE_KAPPA_START`] and lowering kappa tenfold
//! per round (through the spec's kappa) down to a final value, each round
//! run to a tiny residual or to the round-off floor
//! ([`ReferenceSolver::residual_floor`]), at most
//! [`CONVERGE_MAX_ITERATIONS`] iterations, with a longer but still bounded
//! line search ([`CONVERGE_MAX_BACKTRACKS`]). A capped line search does not
//! end a round: only the tolerance or the floor counts as settled. The
//! golden tests compare it with Clarabel; the bench's Clarabel rows are
//! checked against it.

use nalgebra::{DMatrix, DVector, DVectorView};

use newton::Point;

mod continuation;
mod newton;
mod phase1;
mod riccati;
mod runtime_values;
mod start;
mod status;
#[cfg(test)]
mod tests;

pub use continuation::{
    CONVERGE_KAPPA_START, CONVERGE_MAX_BACKTRACKS, CONVERGE_MAX_ITERATIONS, CONVERGE_TOLERANCE,
    Converged, Convergence, converge, convergence_settings,
};
pub use runtime_values::{runtime_value_refused, runtime_values_ok};
pub use status::{Residuals, Status};

pub use crate::algorithm::{
    FRACTION_TO_BOUNDARY, PHASE1_MIN_NORM2, PHASE1_SWEEPS, PULL_INSIDE, SLACK_MARGIN,
};

use crate::instance::params::{Params, StructuredQp};
use crate::spec::problem::{Factorization, Problem, Settings, StatusCode, Value};

/// What one Newton iteration did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationInfo {
    /// The step length taken (0 when nothing moved).
    pub step: f64,
    /// Whether the line search hit its cap (or no direction was found).
    pub capped: bool,
    /// Whether every Phi and Y block could be factored.
    pub factored: bool,
    /// Whether phase 1's shrinks were not enough and the step went a
    /// fraction of the way to the nearest boundary.
    pub to_boundary: bool,
    /// Residual norm before and after the iteration.
    pub residual_before: f64,
    pub residual_after: f64,
}

/// A Newton direction: `(dz, ds, dnu)`.
pub type Direction = (DVector<f64>, DVector<f64>, DVector<f64>);

/// A hard box on one variable of a stage: the rows `c * v <= rhs`, `c = +-1`.
#[derive(Debug, Clone)]
struct BoxedVar {
    /// Index within the stage block.
    local: usize,
    /// (row index within the stage, coefficient +-1).
    rows: Vec<(usize, f64)>,
}

/// The reference solver with its warm start.
#[derive(Debug, Clone)]
pub struct ReferenceSolver {
    problem: Problem,
    settings: Settings,
    kappa: f64,
    z: DVector<f64>,
    s: DVector<f64>,
    nu: DVector<f64>,
    /// Whether z, s and nu hold a solution to shift from.
    has_solution: bool,
    /// Offset and length of each stage block in z.
    offsets: Vec<usize>,
    sizes: Vec<usize>,
    /// Per stage, per row: the index of the row's slack when soft.
    slack_of: Vec<Vec<Option<usize>>>,
    /// Per stage: the variables with hard box rows.
    boxes: Vec<Vec<BoxedVar>>,
    /// Per stage: the hard rows that are not boxes (phase 1 projects onto them).
    projected: Vec<Vec<usize>>,
    /// Per stage, per row: whether the row is hard.
    hard: Vec<Vec<bool>>,
    /// `D_k` for k = 1..=T, stored at index k-1.
    d_blocks: Vec<DMatrix<f64>>,
    /// `F = EF` over stage T's block.
    f_block: DMatrix<f64>,
    /// Per stage, per row: the local indices of its terms, in the spec's order.
    term_order: Vec<Vec<Vec<usize>>>,
    /// The residual at the current point, carried from the last line search
    /// (None: form it from the point).
    point: Option<Point>,
    // Bookkeeping of the current solve.
    iterations: usize,
    capped: bool,
    start_residual: f64,
    /// `||r||^2` at the start of the solve.
    start2: f64,
    /// Whether an iteration of this solve moved the point.
    moved: bool,
    /// Whether every iteration of this solve could factor its system.
    factored: bool,
}

impl ReferenceSolver {
    /// A solver for `problem` with the spec's settings.
    pub fn new(problem: &Problem) -> Self {
        Self::with_settings(problem, problem.settings)
    }

    /// A solver for `problem` with other settings.
    pub fn with_settings(problem: &Problem, settings: Settings) -> Self {
        let settings = resolved(problem, settings);
        let (nx, t) = (problem.nx(), problem.horizon);
        let sizes: Vec<usize> = (0..=t).map(|k| problem.stage_vars(k).len()).collect();
        let offsets: Vec<usize> = (0..=t).map(|k| problem.stage_offset(k)).collect();

        let mut slack_of = Vec::with_capacity(t + 1);
        let mut boxes = Vec::with_capacity(t + 1);
        let mut projected = Vec::with_capacity(t + 1);
        let mut hard = Vec::with_capacity(t + 1);
        let mut n_soft = 0;
        for k in 0..=t {
            let rows = problem.stage_rows(k);
            let mut stage_slacks = Vec::with_capacity(rows.len());
            let mut stage_boxes: Vec<BoxedVar> = Vec::new();
            let mut stage_projected = Vec::new();
            hard.push(rows.iter().map(|r| r.soft.is_none()).collect());
            for (i, row) in rows.iter().enumerate() {
                if row.soft.is_some() {
                    stage_slacks.push(Some(n_soft));
                    n_soft += 1;
                    continue;
                }
                stage_slacks.push(None);
                if let [(var, Value::Fixed(c))] = row.terms.as_slice()
                    && c.abs() == 1.0
                    && let Some(local) = problem.local_index(k, *var)
                {
                    match stage_boxes.iter_mut().find(|b| b.local == local) {
                        Some(b) => b.rows.push((i, *c)),
                        None => stage_boxes.push(BoxedVar {
                            local,
                            rows: vec![(i, *c)],
                        }),
                    }
                } else {
                    stage_projected.push(i);
                }
            }
            stage_boxes.sort_by_key(|b| b.local);
            slack_of.push(stage_slacks);
            boxes.push(stage_boxes);
            projected.push(stage_projected);
        }

        let d_blocks = (1..=t)
            .map(|k| {
                let mut d = DMatrix::zeros(nx, sizes[k]);
                d.view_mut((0, 0), (nx, nx)).fill_with_identity();
                d
            })
            .collect();
        let f_block = problem.ef();
        let term_order = (0..=t)
            .map(|k| {
                problem
                    .stage_rows(k)
                    .iter()
                    .map(|row| {
                        row.terms
                            .iter()
                            .map(|&(var, _)| problem.local_index(k, var).expect("stage variable"))
                            .collect()
                    })
                    .collect()
            })
            .collect();

        let nz = problem.nz();
        ReferenceSolver {
            problem: problem.clone(),
            settings,
            kappa: settings.kappa,
            z: DVector::zeros(nz),
            s: DVector::zeros(n_soft),
            nu: DVector::zeros(problem.n_eq()),
            has_solution: false,
            offsets,
            sizes,
            slack_of,
            boxes,
            projected,
            hard,
            d_blocks,
            f_block,
            term_order,
            point: None,
            iterations: 0,
            capped: false,
            start_residual: 0.0,
            start2: 0.0,
            moved: false,
            factored: true,
        }
    }

    /// Forget the warm start: the next solve starts cold.
    pub fn reset(&mut self) {
        self.z.fill(0.0);
        self.s.fill(0.0);
        self.nu.fill(0.0);
        self.has_solution = false;
        self.point = None;
    }

    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    pub fn set_settings(&mut self, settings: Settings) {
        self.settings = resolved(&self.problem, settings);
        self.point = None;
    }

    /// The barrier weight the iterations use.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// Change the barrier weight (continuation); the point is kept.
    pub fn set_kappa(&mut self, kappa: f64) {
        self.kappa = kappa;
        self.point = None;
    }

    /// One solve with the spec's settings: start, `settings.iterations`
    /// Newton iterations, status.
    ///
    /// `params` must fit the problem ([`crate::instance::params_file::check_params`]).
    pub fn solve(&mut self, params: &Params) -> Status {
        self.solve_with(params, self.settings.iterations, self.settings.kappa)
    }

    /// One solve with a given number of iterations and kappa.
    ///
    /// Parameters [`ReferenceSolver::check_params`] refuses give
    /// [`StatusCode::InvalidParams`] and change nothing; a solve that ends
    /// [`StatusCode::Stalled`] or [`StatusCode::NotFinite`] forgets the warm
    /// start, so the next one starts cold.
    pub fn solve_with(&mut self, params: &Params, iterations: usize, kappa: f64) -> Status {
        if !self.check_params(params) {
            return Status {
                iterations: 0,
                primal_residual: 0.0,
                dual_residual: 0.0,
                start_residual: 0.0,
                line_search_capped: false,
                gap_bound: self.settings.kappa * self.problem.barrier_terms() as f64,
                finite: true,
                factored: true,
                code: StatusCode::InvalidParams,
                converged: false,
            };
        }
        self.kappa = kappa;
        let qp = StructuredQp::new(&self.problem, params);
        self.start_on(params, &qp);
        for _ in 0..iterations {
            self.iterate(&qp);
        }
        self.finish(&qp)
    }

    /// The status at the end of a solve, as the generated `finish` reports
    /// it: after [`StatusCode::Stalled`] or [`StatusCode::NotFinite`] the
    /// warm start is forgotten.
    pub fn finish(&mut self, qp: &StructuredQp) -> Status {
        let point = self.point(qp);
        let status = self.status_of(&point);
        self.point = Some(point);
        if status.code.forgets_warm_start() {
            self.has_solution = false;
        }
        status
    }

    /// One Newton iteration with the bounded two-phase line search.
    pub fn iterate(&mut self, qp: &StructuredQp) -> IterationInfo {
        let point = match self.point.take() {
            Some(p) => p,
            None => self.point(qp),
        };
        let residual_before = point.norm();
        let mut info = IterationInfo {
            step: 0.0,
            capped: true,
            factored: false,
            to_boundary: false,
            residual_before,
            residual_after: residual_before,
        };
        self.iterations += 1;
        let Some(dir) = self.step_at(qp, &point) else {
            self.capped = true;
            self.factored = false;
            self.point = Some(point);
            return info;
        };
        info.factored = true;
        let search = self.line_search(qp, &point, &dir);
        let step = search.step;
        self.capped |= search.capped;
        info.step = step;
        info.capped = search.capped;
        info.to_boundary = search.to_boundary;
        match search.trial {
            Some(trial) => {
                self.moved = true;
                self.z += &dir.dz * step;
                self.s += &dir.ds * step;
                self.nu += &dir.dnu * step;
                info.residual_after = trial.norm();
                self.point = Some(trial);
            }
            None => self.point = Some(point),
        }
        info
    }

    /// The Newton direction `(dz, ds, dnu)` at the current point; NaN
    /// everywhere when a block cannot be factored.
    pub fn newton_step(&self, qp: &StructuredQp) -> Direction {
        match self.step_at(qp, &self.point(qp)) {
            Some(d) => (d.dz, d.ds, d.dnu),
            None => (
                DVector::from_element(self.z.len(), f64::NAN),
                DVector::from_element(self.s.len(), f64::NAN),
                DVector::from_element(self.nu.len(), f64::NAN),
            ),
        }
    }

    /// Every `t_i > 0` and every `s_i > 0` at `(z, s)` (checked from scratch).
    #[cfg(test)]
    fn strictly_feasible(&self, qp: &StructuredQp, z: &DVector<f64>, s: &DVector<f64>) -> bool {
        if !s.iter().all(|&x| x > 0.0) {
            return false;
        }
        qp.stages.iter().enumerate().all(|(k, stage)| {
            let zk = z.rows(self.offsets[k], self.sizes[k]);
            stage
                .rows
                .iter()
                .enumerate()
                .all(|(i, row)| row_margin(row, &zk, self.slack_of[k][i].map(|j| s[j])) > 0.0)
        })
    }

    /// `C z` (dynamics rows, then terminal rows).
    fn apply_c(&self, qp: &StructuredQp, z: &DVector<f64>) -> DVector<f64> {
        let (nx, nu, t) = (qp.nx, qp.nu, qp.horizon);
        let nf = qp.ef.nrows();
        let mut out = DVector::zeros(t * nx + nf);
        for k in 0..t {
            let mut row =
                z.rows(self.x_offset(k + 1), nx) - &qp.b[k] * z.rows(self.du_offset(k), nu);
            if k >= 1 {
                row -= &qp.a[k] * z.rows(self.x_offset(k), nx);
            }
            out.rows_mut(k * nx, nx).copy_from(&row);
        }
        if nf > 0 {
            let term = &qp.ef * z.rows(self.x_offset(t), nx);
            out.rows_mut(t * nx, nf).copy_from(&term);
        }
        out
    }

    /// `C' nu`.
    fn apply_ct(&self, qp: &StructuredQp, nu_vec: &DVector<f64>) -> DVector<f64> {
        let (nx, nu, t) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        let nf = self.f_block.nrows();
        let mut out = DVector::zeros(self.z.len());
        for k in 0..t {
            let (a, b) = (&qp.a[k], &qp.b[k]);
            let nk = nu_vec.rows(k * nx, nx);
            let mut x_next = out.rows_mut(self.x_offset(k + 1), nx);
            x_next += nk;
            let mut du = out.rows_mut(self.du_offset(k), nu);
            du -= b.transpose() * nk;
            if k >= 1 {
                let mut x = out.rows_mut(self.x_offset(k), nx);
                x -= a.transpose() * nk;
            }
        }
        if nf > 0 {
            let mut x_t = out.rows_mut(self.x_offset(t), nx);
            x_t += self.f_block.transpose() * nu_vec.rows(t * nx, nf);
        }
        out
    }

    /// `b`: the dynamics right-hand sides, then `eF`.
    fn rhs_b(&self, qp: &StructuredQp) -> DVector<f64> {
        let nx = qp.nx;
        let mut b = DVector::zeros(self.nu.len());
        for (k, bk) in qp.b_dyn.iter().enumerate() {
            b.rows_mut(k * nx, nx).copy_from(bk);
        }
        b.rows_mut(qp.horizon * nx, qp.ef_rhs.len())
            .copy_from(&qp.ef_rhs);
        b
    }

    /// `E_k` of dynamics block k (0..T): `[-B(k)]` at k = 0, `[-A(k) -B(k)]` after.
    fn e_block(&self, qp: &StructuredQp, k: usize) -> DMatrix<f64> {
        let (nx, nu) = (self.problem.nx(), self.problem.nu());
        let mut e = DMatrix::zeros(nx, self.sizes[k]);
        if k == 0 {
            e.copy_from(&(-&qp.b[k]));
        } else {
            e.view_mut((0, 0), (nx, nx)).copy_from(&(-&qp.a[k]));
            e.view_mut((0, nx), (nx, nu)).copy_from(&(-&qp.b[k]));
        }
        e
    }

    /// Offset of x(k), k in 1..=T, in z.
    fn x_offset(&self, k: usize) -> usize {
        self.offsets[k]
    }

    /// Offset of du(k), k in 0..T, in z.
    fn du_offset(&self, k: usize) -> usize {
        self.offsets[k] + if k >= 1 { self.problem.nx() } else { 0 }
    }

    /// The decision vector `(du(0), x(1), ..., du(T-1), x(T))`.
    pub fn z(&self) -> &DVector<f64> {
        &self.z
    }

    /// The soft rows' slacks (numbered as in the module docs).
    pub fn slacks(&self) -> &DVector<f64> {
        &self.s
    }

    /// The multipliers of the equality rows (dynamics, then terminal).
    pub fn nu(&self) -> &DVector<f64> {
        &self.nu
    }

    /// du(0): the decision to apply now.
    pub fn first_input(&self) -> DVector<f64> {
        self.z
            .rows(self.du_offset(0), self.problem.nu())
            .into_owned()
    }

    /// du(0..T).
    pub fn inputs(&self) -> Vec<DVector<f64>> {
        (0..self.problem.horizon)
            .map(|k| {
                self.z
                    .rows(self.du_offset(k), self.problem.nu())
                    .into_owned()
            })
            .collect()
    }

    /// x(1..=T).
    pub fn states(&self) -> Vec<DVector<f64>> {
        (1..=self.problem.horizon)
            .map(|k| {
                self.z
                    .rows(self.x_offset(k), self.problem.nx())
                    .into_owned()
            })
            .collect()
    }
}

/// `max` as the generated code writes it (`if a > b { a } else { b }`).
fn max_as_emitted(a: f64, b: f64) -> f64 {
    crate::describe::interp::max(a, b)
}

/// `min` as the generated code writes it.
fn min_as_emitted(a: f64, b: f64) -> f64 {
    crate::describe::interp::min(a, b)
}

/// `settings` with `auto` resolved as the solver description resolves it
/// (a problem from [`crate::parse_problem`] has it resolved already).
fn resolved(problem: &Problem, settings: Settings) -> Settings {
    if settings.factorization != Factorization::Auto {
        return settings;
    }
    let mut p = problem.clone();
    p.settings = settings;
    let factorization = crate::describe::describe(&p, crate::describe::Options::default())
        .map_or(Factorization::Schur, |program| program.factorization);
    Settings {
        factorization,
        ..settings
    }
}

/// `t = f + s - a' z_k` (s only for soft rows).
fn row_margin(
    row: &crate::instance::params::NumericRow,
    zk: &DVectorView<f64>,
    s: Option<f64>,
) -> f64 {
    row.rhs + s.unwrap_or(0.0) - row.a.dot(zk)
}
