//! The convergence helper (not the embedded algorithm): Newton at one kappa
//! to a tolerance or the round-off floor, and continuation along the central
//! path (module docs of [`crate::reference`], "Convergence helper").

use super::{ReferenceSolver, Status, row_margin};
use crate::instance::params::{Params, StructuredQp};
use crate::spec::problem::{Problem, Settings};

impl ReferenceSolver {
    /// Run Newton at the current kappa from the current point until the
    /// residual norm is at most `tolerance` or at the round-off floor
    /// ([`ReferenceSolver::residual_floor`], times 10), or `max_iterations`
    /// are done. A capped line search is no reason to stop: from a cold
    /// start the fraction-to-the-boundary step is capped and still makes
    /// progress, and only the floor says the residual cannot fall further.
    pub fn converge_at(
        &mut self,
        qp: &StructuredQp,
        tolerance: f64,
        max_iterations: usize,
    ) -> Convergence {
        let mut done = Convergence {
            iterations: 0,
            residual: self.residuals(qp).norm(),
            reached: false,
            capped: 0,
        };
        let goal = |solver: &Self| tolerance.max(10.0 * solver.residual_floor(qp));
        while done.iterations < max_iterations {
            if done.residual <= goal(self) {
                break;
            }
            let info = self.iterate(qp);
            done.iterations += 1;
            done.residual = info.residual_after;
            done.capped += usize::from(info.capped);
        }
        done.reached = done.residual <= goal(self);
        done
    }

    /// How accurately the residual norm can be computed at the current point:
    /// each `kappa / t` carries the rounding of `t = f + s - a'z`,
    /// `eps (|f| + s + sum |a_j z_j|)`, amplified by `kappa / t^2`. Near the
    /// solution with small kappa this floor (about multiplier^2 eps / kappa)
    /// is far above any fixed tolerance.
    pub fn residual_floor(&self, qp: &StructuredQp) -> f64 {
        let mut sum = 0.0;
        for (k, stage) in qp.stages.iter().enumerate() {
            let zk = self.z.rows(self.offsets[k], self.sizes[k]);
            for (i, row) in stage.rows.iter().enumerate() {
                let s = self.slack_of[k][i].map_or(0.0, |j| self.s[j]);
                let t = row_margin(row, &zk, Some(s));
                let magnitude = row.rhs.abs()
                    + s
                    + row
                        .a
                        .iter()
                        .zip(zk.iter())
                        .map(|(a, z)| (a * z).abs())
                        .sum::<f64>();
                let error = self.kappa / (t * t) * f64::EPSILON * magnitude;
                // once in r_d (times |a|) and, for soft rows, once in r_s
                sum += error
                    * error
                    * (row.a.norm_squared()
                        + if self.slack_of[k][i].is_some() {
                            1.0
                        } else {
                            0.0
                        });
            }
        }
        sum.sqrt()
    }

    /// Continuation: converge at `from`, then at kappa lowered tenfold per
    /// round (the last round exactly at `to`). Returns whether every round
    /// reached its tolerance or the round-off floor ([`Convergence::reached`]).
    /// Leaves kappa at `to`.
    pub fn continuation(&mut self, qp: &StructuredQp, from: f64, to: f64) -> bool {
        let mut kappa = from;
        let mut settled = true;
        loop {
            self.set_kappa(kappa);
            settled &= self
                .converge_at(qp, CONVERGE_TOLERANCE, CONVERGE_MAX_ITERATIONS)
                .reached;
            if kappa <= to {
                return settled;
            }
            kappa = (kappa * 0.1).max(to);
        }
    }
}

/// Line-search cap of [`converge`]: with beta = 0.9 the shortest step is about 2e-3.
pub const CONVERGE_MAX_BACKTRACKS: usize = 60;
/// Residual norm [`converge`] drives each round to.
pub const CONVERGE_TOLERANCE: f64 = 1e-9;
/// Newton iterations [`converge`] allows per kappa.
pub const CONVERGE_MAX_ITERATIONS: usize = 200;
/// Where [`converge`] starts its continuation: far from the boundaries, where
/// the fixed-kappa Newton method takes long steps even from a poor start.
pub const CONVERGE_KAPPA_START: f64 = 1.0;

/// The settings [`converge`] uses: the spec's, cold start, long line search.
pub fn convergence_settings(problem: &Problem) -> Settings {
    Settings {
        max_backtracks: CONVERGE_MAX_BACKTRACKS,
        warm_start: false,
        ..problem.settings
    }
}

/// How [`ReferenceSolver::converge_at`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Convergence {
    pub iterations: usize,
    /// Residual norm at the end.
    pub residual: f64,
    /// The residual norm reached the tolerance or the round-off floor: the
    /// only way a round counts as settled (the iteration cap does not).
    pub reached: bool,
    /// Iterations whose line search hit its cap (they count, and do not stop the round).
    pub capped: usize,
}

/// A solver run to convergence (the golden tests and the bench; see the module docs).
#[derive(Debug, Clone)]
pub struct Converged {
    pub solver: ReferenceSolver,
    pub status: Status,
    /// Whether every round settled ([`Convergence::reached`]). Not a proof of
    /// optimality: the golden tests compare the point with Clarabel's.
    pub converged: bool,
    /// The kappa of the last round.
    pub kappa: f64,
}

/// Newton to convergence along the central path: kappa from
/// [`CONVERGE_KAPPA_START`] (or `kappa_final`, when larger) lowered tenfold
/// per round, each round converged, down to `kappa_final`. The spec's kappa
/// is one of the rounds when `kappa_final` is below it.
pub fn converge(problem: &Problem, params: &Params, kappa_final: f64) -> Converged {
    let qp = StructuredQp::new(problem, params);
    let mut solver = ReferenceSolver::with_settings(problem, convergence_settings(problem));
    let kappa_spec = problem.settings.kappa;
    let start = CONVERGE_KAPPA_START.max(kappa_final);
    solver.set_kappa(start);
    solver.start_on(params, &qp);
    let mut converged = true;
    if kappa_final < kappa_spec {
        converged &= solver.continuation(&qp, start, kappa_spec);
        converged &= solver.continuation(&qp, kappa_spec, kappa_final);
    } else {
        converged &= solver.continuation(&qp, start, kappa_final);
    }
    let status = solver.status(&qp);
    Converged {
        solver,
        status,
        converged,
        kappa: kappa_final,
    }
}
