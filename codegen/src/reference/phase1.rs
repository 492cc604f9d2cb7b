//! Phase 1 of the start: bring the start inside every hard row that is not a
//! box (a hard polytope row, any other hard row of several terms), so the
//! barrier is defined at the first Newton iterate.
//!
//! The rows of stage k involve only z_k = (x(k), du(k)), and the
//! infeasible-start Newton method does not need the dynamics to hold at the
//! start, so each stage is made feasible on its own: [`PHASE1_SWEEPS`]
//! sweeps of cyclic projections. In a sweep, every projected row that the
//! point breaks or touches (`a' z - f >= 0`) moves z_k along `a` to
//! `a' z = f - m`, `m = PULL_INSIDE max(1, |f|)` (the margin of a one-sided
//! box), then the hard boxes are clipped again (`pull_inside`). A row the
//! point holds strictly is not touched, so a warm start inside the rows is
//! kept as it is. Alternating projections onto convex sets reach their
//! common interior when it is not thin; where it is empty or thin, the
//! start may still break a row after the sweeps, and the solve's status
//! says so (`HardRowBroken`, measured at the returned point).
//!
//! The same arithmetic, in the same order, is traced in
//! `describe/solver/phase1.rs`.

use crate::instance::params::StructuredQp;

use super::{ReferenceSolver, max_as_emitted};
use crate::algorithm::{PHASE1_MIN_NORM2, PHASE1_SWEEPS, PULL_INSIDE};

impl ReferenceSolver {
    /// The projections of one sweep and the boxes clipped again, for every
    /// stage with projected rows.
    pub(super) fn phase1(&mut self, qp: &StructuredQp) {
        for k in 0..self.projected.len() {
            if self.projected[k].is_empty() {
                continue;
            }
            for _ in 0..PHASE1_SWEEPS {
                for n in 0..self.projected[k].len() {
                    let i = self.projected[k][n];
                    self.project_row(qp, k, i);
                }
                self.pull_inside_stage(qp, k);
            }
        }
    }

    /// Move z_k along row i's coefficients onto `a' z = f - m` when
    /// `a' z - f >= 0` (or is NaN).
    fn project_row(&mut self, qp: &StructuredQp, k: usize, i: usize) {
        let (offset, size) = (self.offsets[k], self.sizes[k]);
        let zk: Vec<f64> = self.z.as_slice()[offset..offset + size].to_vec();
        let az = self.row_dot(qp, k, i, &zk);
        let f = qp.stages[k].rows[i].rhs;
        let violation = az - f;
        if violation < 0.0 {
            return;
        }
        let margin = PULL_INSIDE * max_as_emitted(1.0, max_as_emitted(f, -f));
        let norm2 = self.terms(qp, k, i).fold(0.0, |acc, (_, a)| acc + a * a);
        let c = (violation + margin) / max_as_emitted(norm2, PHASE1_MIN_NORM2);
        let terms: Vec<(usize, f64)> = self.terms(qp, k, i).collect();
        for (l, a) in terms {
            self.z[offset + l] -= c * a;
        }
    }
}
