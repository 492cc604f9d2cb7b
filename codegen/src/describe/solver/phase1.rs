//! Phase 1 of the start (`reference/phase1.rs`, where the method is
//! written up): per stage, `PHASE1_SWEEPS` sweeps of projections onto the
//! hard rows that are not boxes, each sweep followed by the boxes' clip
//! (`pull_inside`). A row the point holds strictly is not touched.

use crate::algorithm::{PHASE1_MIN_NORM2, PHASE1_SWEEPS, PULL_INSIDE};
use crate::describe::trace::{CondKind, Stage, Sym, Tracer};
use crate::spec::problem::Value;

use super::{Desc, Row};

/// Whether phase 1 projects onto `row`: hard, and not a box (one term with
/// coefficient +-1, which `pull_inside` clips).
pub(super) fn projected(row: &Row) -> bool {
    let is_box = matches!(
        row.terms.as_slice(),
        [(_, Value::Fixed(c))] if *c == 1.0 || *c == -1.0
    );
    row.soft.is_none() && !is_box
}

impl Desc<'_> {
    /// Whether stage k has rows phase 1 projects onto.
    pub(super) fn has_projected_rows(&self, k: usize) -> bool {
        self.rows[k].iter().any(projected)
    }

    /// Phase 1 for one stage (called only where it has projected rows).
    pub(super) fn phase1(&mut self, st: Stage) {
        let k = st.representative();
        let rows: Vec<Row> = self.rows[k]
            .iter()
            .filter(|r| projected(r))
            .cloned()
            .collect();
        for sweep in 0..PHASE1_SWEEPS {
            self.t.comment(format!(
                "phase 1, sweep {}: project onto the hard rows it breaks",
                sweep + 1
            ));
            for r in &rows {
                self.project_row(st, k, r);
            }
            self.pull_inside(st);
        }
    }

    /// When `a' z - f >= 0` (or NaN): `z -= (a' z - f + m) / max(||a||^2,
    /// PHASE1_MIN_NORM2) a`, `m = PULL_INSIDE max(1, |f|)`.
    fn project_row(&mut self, st: Stage, k: usize, r: &Row) {
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let (terms, f) = self.row_numbers(r, st);
        let az = self.row_dot(&terms, &z);
        let violation = self.t.sub(az, f);
        let (ax, adu, nx) = (self.a.x, self.a.du, self.nx);
        self.t.if_then(
            |_| (violation, CondKind::Lt, Sym::ZERO),
            |_| {},
            |t: &mut Tracer| {
                let nf = t.neg(f);
                let af = t.max(f, nf);
                let m1 = t.max(Sym::ONE, af);
                let margin = t.mul(Sym::C(PULL_INSIDE), m1);
                let mut norm2 = Sym::ZERO;
                for &(_, a) in &terms {
                    norm2 = t.fma(norm2, a, a);
                }
                let floor = t.max(norm2, Sym::C(PHASE1_MIN_NORM2));
                let num = t.add(violation, margin);
                let c = t.div(num, floor);
                for &(col, a) in &terms {
                    let ca = t.mul(c, a);
                    let v = t.sub(z[col], ca);
                    if col < nx {
                        t.store(ax, st.here(), col, v);
                    } else {
                        t.store(adu, st.here(), col - nx, v);
                    }
                }
            },
        );
    }
}
