//! What a solve reports: the residuals at a point and the status built from
//! them, by the rules the generated `finish` follows.

use nalgebra::DVector;

use super::newton::Point;
use super::{ReferenceSolver, row_margin};
use crate::instance::params::StructuredQp;
use crate::spec::problem::StatusCode;

/// What one solve reports (the generated solvers report the same fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// Newton iterations done.
    pub iterations: u32,
    /// `||r_p||` at the returned point.
    pub primal_residual: f64,
    /// `||(r_d, r_s)||` at the returned point.
    pub dual_residual: f64,
    /// Full residual norm at the starting (warm or cold) point.
    pub start_residual: f64,
    /// Whether any line search hit its cap (or found no direction).
    pub line_search_capped: bool,
    /// `kappa * p`: the bound on suboptimality at the barrier problem's solution.
    pub gap_bound: f64,
    /// Whether z, the slacks and nu are all finite.
    pub finite: bool,
    /// Whether every iteration's factorisation gave a direction (a pivot
    /// that is not positive gives none: that iteration did not move).
    pub factored: bool,
    /// How the solve ended (see [`StatusCode`]).
    pub code: StatusCode,
    /// `code` is `Ok` and the dual residual is within the primal tolerance
    /// (`solver.primal_tolerance`) too: the barrier problem's solution, within
    /// `gap_bound` of the QP's optimum (the generated `Status::converged`).
    pub converged: bool,
}

impl Status {
    /// Full residual norm at the returned point.
    pub fn residual(&self) -> f64 {
        self.primal_residual.hypot(self.dual_residual)
    }

    /// The first input may be applied ([`StatusCode::is_usable`]: `Ok`, or
    /// `PrimalResidual`, a fixed-iteration solve not converged yet).
    pub fn is_good(&self) -> bool {
        self.code.is_usable()
    }
}

/// The residuals at one point (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// `r_d`, length nz.
    pub dual: DVector<f64>,
    /// `r_s`, one per soft row.
    pub slack: DVector<f64>,
    /// `r_p = C z - b`, dynamics rows then terminal rows.
    pub primal: DVector<f64>,
}

impl Residuals {
    /// `||(r_d, r_s, r_p)||_2`.
    pub fn norm(&self) -> f64 {
        (sum_squares(&self.dual) + sum_squares(&self.slack) + sum_squares(&self.primal)).sqrt()
    }

    /// `||(r_d, r_s)||_2`.
    pub fn dual_norm(&self) -> f64 {
        (sum_squares(&self.dual) + sum_squares(&self.slack)).sqrt()
    }

    /// `||r_p||_2`.
    pub fn primal_norm(&self) -> f64 {
        sum_squares(&self.primal).sqrt()
    }
}

fn sum_squares(v: &DVector<f64>) -> f64 {
    v.iter().map(|x| x * x).sum()
}

impl ReferenceSolver {
    /// The residuals at the current point.
    pub fn residuals(&self, qp: &StructuredQp) -> Residuals {
        self.residuals_at(qp, &self.z, &self.s, &self.nu)
    }

    /// The residuals at any point, with the current kappa.
    pub fn residuals_at(
        &self,
        qp: &StructuredQp,
        z: &DVector<f64>,
        s: &DVector<f64>,
        nu: &DVector<f64>,
    ) -> Residuals {
        let kappa = self.kappa;
        let mut dual = self.apply_ct(qp, nu);
        let mut slack = DVector::zeros(s.len());
        for (k, stage) in qp.stages.iter().enumerate() {
            let (o, n) = (self.offsets[k], self.sizes[k]);
            let zk = z.rows(o, n);
            let mut rk = &stage.h * zk * 2.0 + &stage.g;
            for (i, row) in stage.rows.iter().enumerate() {
                let sj = self.slack_of[k][i].map(|j| s[j]);
                let tt = row_margin(row, &zk, sj);
                rk += (kappa / tt) * &row.a;
                if let (Some(j), Some(soft)) = (self.slack_of[k][i], row.soft) {
                    slack[j] = soft.rho1 + 2.0 * soft.rho2 * s[j] - kappa / tt - kappa / s[j];
                }
            }
            let mut dk = dual.rows_mut(o, n);
            dk += rk;
        }
        let primal = self.apply_c(qp, z) - self.rhs_b(qp);
        Residuals {
            dual,
            slack,
            primal,
        }
    }

    /// The status at the current point, measured there (the residual is
    /// formed from (z, s, nu), not carried from the line search), as the
    /// generated `finish` measures it.
    pub fn status(&self, qp: &StructuredQp) -> Status {
        self.status_of(&self.point(qp))
    }

    pub(super) fn status_of(&self, p: &Point) -> Status {
        let (primal_residual, dual_residual) = p.norms();
        let finite = self
            .z
            .iter()
            .chain(self.s.iter())
            .chain(self.nu.iter())
            .all(|x| x.is_finite());
        let code = self.code(p, finite);
        Status {
            iterations: self.iterations as u32,
            primal_residual,
            dual_residual,
            start_residual: self.start_residual,
            line_search_capped: self.capped,
            gap_bound: self.kappa * self.problem.barrier_terms() as f64,
            finite,
            factored: self.factored,
            code,
            converged: code == StatusCode::Ok && dual_residual <= self.settings.primal_tolerance,
        }
    }

    /// The status code from the point's measured residuals: each test in
    /// rising order of seriousness overrides the one before (the generated
    /// `finish` makes the same tests).
    fn code(&self, p: &Point, finite: bool) -> StatusCode {
        let tol = self.settings.primal_tolerance;
        let (res2, rp2) = (p.res2, p.rp2);
        let floor = self.settings.precision.primal_floor();
        let mut code = StatusCode::Ok;
        if rp2 > tol * tol + p.scale2 * (floor * floor) {
            code = StatusCode::PrimalResidual;
        }
        if res2 > self.start2 {
            code = StatusCode::ResidualGrew;
        }
        if !self.moved {
            code = StatusCode::Stalled;
        }
        if p.broken > tol {
            code = StatusCode::HardRowBroken;
        }
        // NaN unless the solution and both residual norms are finite
        let z = (0.0 * res2 + 0.0 * self.start2) + (1.0 - f64::from(u8::from(finite)));
        if z.is_nan() || z > 0.0 {
            code = StatusCode::NotFinite;
        }
        code
    }
}
