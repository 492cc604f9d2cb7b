//! The start of a solve: the warm start shifted by one stage (or the cold
//! start rolled on from x0), hard boxes pulled inside, soft rows' slacks
//! raised above their violation (module docs of [`crate::reference`]).

use super::ReferenceSolver;
use crate::algorithm::{PULL_INSIDE, SLACK_MARGIN};
use crate::instance::params::{Params, StructuredQp};

impl ReferenceSolver {
    /// Set up the starting point of a solve (cold or warm, pulled inside,
    /// slacks raised) and reset the solve's bookkeeping.
    pub fn start(&mut self, params: &Params) {
        let qp = StructuredQp::new(&self.problem, params);
        self.start_on(params, &qp);
    }

    pub(super) fn start_on(&mut self, params: &Params, qp: &StructuredQp) {
        let (nx, t) = (self.problem.nx(), self.problem.horizon);
        if self.settings.warm_start && self.has_solution {
            self.shift(params, qp);
        } else {
            // Cold: du = 0 and the states rolled on from x0.
            self.z.fill(0.0);
            let mut x = params.x0.clone();
            for k in 1..=t {
                x = &qp.a[k - 1] * &x + &params.w;
                let o = self.x_offset(k);
                self.z.rows_mut(o, nx).copy_from(&x);
            }
            self.nu.fill(0.0);
        }
        self.pull_inside(qp);
        self.phase1(qp);
        self.raise_slacks(qp);
        self.has_solution = true;
        self.iterations = 0;
        self.capped = false;
        self.moved = false;
        self.factored = true;
        let point = self.point(qp);
        self.start_residual = point.norm();
        self.start2 = point.res2;
        self.point = Some(point);
    }

    /// Warm start: shift z and nu by one stage and roll x(T) on.
    fn shift(&mut self, params: &Params, qp: &StructuredQp) {
        let (nx, nu, t) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        let old = self.z.clone();
        for k in 0..t - 1 {
            let (to, from) = (self.du_offset(k), self.du_offset(k + 1));
            self.z.rows_mut(to, nu).copy_from(&old.rows(from, nu));
        }
        for k in 1..t {
            let (to, from) = (self.x_offset(k), self.x_offset(k + 1));
            self.z.rows_mut(to, nx).copy_from(&old.rows(from, nx));
        }
        let last_du = self.du_offset(t - 1);
        self.z.rows_mut(last_du, nu).fill(0.0);
        let xt = self.x_offset(t);
        // x(T+1) = A(T-1) x(T) + w: the last step's model.
        let rolled = &qp.a[t - 1] * old.rows(xt, nx) + &params.w;
        self.z.rows_mut(xt, nx).copy_from(&rolled);

        let old_nu = self.nu.clone();
        for k in 0..t - 1 {
            self.nu
                .rows_mut(k * nx, nx)
                .copy_from(&old_nu.rows((k + 1) * nx, nx));
        }
    }

    /// Clip variables with hard box rows strictly inside their box.
    fn pull_inside(&mut self, qp: &StructuredQp) {
        for k in 0..self.boxes.len() {
            self.pull_inside_stage(qp, k);
        }
    }

    /// [`ReferenceSolver::pull_inside`] for stage k.
    pub(super) fn pull_inside_stage(&mut self, qp: &StructuredQp, k: usize) {
        {
            let o = self.offsets[k];
            for bv in &self.boxes[k] {
                let mut lower = f64::NEG_INFINITY;
                let mut upper = f64::INFINITY;
                for &(i, c) in &bv.rows {
                    let bound = qp.stages[k].rows[i].rhs / c;
                    if c > 0.0 {
                        upper = upper.min(bound);
                    } else {
                        lower = lower.max(bound);
                    }
                }
                let (has_l, has_u) = (lower.is_finite(), upper.is_finite());
                let margin = if has_l && has_u {
                    if upper - lower <= 0.0 {
                        continue;
                    }
                    PULL_INSIDE * (upper - lower)
                } else if has_l {
                    PULL_INSIDE * lower.abs().max(1.0)
                } else {
                    PULL_INSIDE * upper.abs().max(1.0)
                };
                let v = &mut self.z[o + bv.local];
                if has_l && *v < lower + margin {
                    *v = lower + margin;
                }
                if has_u && *v > upper - margin {
                    *v = upper - margin;
                }
            }
        }
    }

    /// `s_i = max(a_i' z - f_i, 0) + SLACK_MARGIN` for every soft row, `a_i' z`
    /// summed in the spec's order of the terms as the description sums it
    /// (nalgebra's `dot` sums in interleaved partial sums: a row of three or
    /// more terms then differed in the last bits).
    fn raise_slacks(&mut self, qp: &StructuredQp) {
        for (k, stage) in qp.stages.iter().enumerate() {
            let (offset, size) = (self.offsets[k], self.sizes[k]);
            for (i, row) in stage.rows.iter().enumerate() {
                if let Some(j) = self.slack_of[k][i] {
                    let az = self.row_dot(qp, k, i, &self.z.as_slice()[offset..offset + size]);
                    self.s[j] = (az - row.rhs).max(0.0) + SLACK_MARGIN;
                }
            }
        }
    }
}
