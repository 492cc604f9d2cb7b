//! The `[terminal]` equalities, and the reachability check that keeps the
//! Newton system non-singular whatever the weights.

use nalgebra::DMatrix;
use toml::Spanned;

use crate::error::SpecError;
use crate::spec::file::TerminalSpec;
use crate::spec::problem::{TerminalRow, Var};

use super::Source;
use super::boxes::{HardBound, names_of};
use super::model::Variables;

impl Source<'_> {
    /// The terminal equalities. They must be reachable: `EF dx(T)` must take
    /// any value as the inputs vary over the horizon (`reachable` is a basis
    /// of the states the inputs reach in `horizon` steps), or the Newton
    /// system is singular whatever the weights.
    pub(super) fn terminal(
        &self,
        specs: &[TerminalSpec],
        vars: &Variables,
        hard: &[HardBound],
        reachable: &DMatrix<f64>,
        horizon: usize,
    ) -> Result<Vec<TerminalRow>, SpecError> {
        let mut rows: Vec<TerminalRow> = Vec::new();
        for (index, spec) in specs.iter().enumerate() {
            let field = format!("terminal[{index}]");
            // Without `value` in the file, point at `on`.
            let value_span = if spec.value.span() == (0..0) {
                spec.on.span()
            } else {
                spec.value.span()
            };
            let value = self.finite(
                &format!("{field}.value"),
                &Spanned::new(value_span.clone(), *spec.value.get_ref()),
            )?;
            let on = format!("{field}.on");
            let (names, listed) = names_of(spec.on.get_ref());
            for (var, name) in self.targets(&on, &names, listed, spec.on.span(), vars)? {
                let Var::State(state) = var else {
                    return Err(self.error_at(
                        on,
                        spec.on.span(),
                        format!(
                            "expected a state (terminal equalities act on x(T)), \
                             `{name}` is an {}",
                            vars.input_word
                        ),
                    ));
                };
                if rows.iter().any(|r| r.state == state) {
                    return Err(self.error_at(
                        on,
                        spec.on.span(),
                        format!("`{name}` already has a terminal equality; expected one per state"),
                    ));
                }
                if let Some(h) = hard
                    .iter()
                    .find(|h| h.var == var && !(h.lower < value && value < h.upper))
                {
                    return Err(self.error_at(
                        format!("{field}.value"),
                        value_span,
                        format!(
                            "{name}(T) = {value} contradicts the hard bound of boxes[{}] \
                             ({} <= {name} <= {}); expected a value strictly inside it",
                            h.origin, h.lower, h.upper
                        ),
                    ));
                }
                rows.push(TerminalRow { state, value });
                let selected = DMatrix::from_fn(rows.len(), reachable.ncols(), |i, j| {
                    reachable[(rows[i].state, j)]
                });
                if numerical_rank(&selected) < rows.len() {
                    return Err(self.error_at(
                        on,
                        spec.on.span(),
                        format!(
                            "{name}(T) cannot be reached within the horizon ({horizon}) \
                             independently of the terminal rows before it (the inputs do not \
                             move it), so the Newton system is singular; expected terminal \
                             equalities the inputs can reach within the horizon"
                        ),
                    ));
                }
            }
        }
        Ok(rows)
    }
}

/// An orthonormal basis of the states reachable from 0 in `steps` steps of
/// `x(k+1) = A x(k) + B u(k)`: span(B, A B, ..., A^(steps-1) B), built by
/// orthonormalising as it grows (powers of A are never formed, so an
/// unstable A does not overflow).
pub(super) fn reachable_basis(a: &DMatrix<f64>, b: &DMatrix<f64>, steps: usize) -> DMatrix<f64> {
    let n = a.nrows();
    let mut basis = orthonormal_columns(b);
    for _ in 1..steps {
        if basis.ncols() == n {
            break;
        }
        let next = a * &basis;
        let mut both = DMatrix::zeros(n, b.ncols() + next.ncols());
        both.view_mut((0, 0), (n, b.ncols())).copy_from(b);
        both.view_mut((0, b.ncols()), (n, next.ncols()))
            .copy_from(&next);
        let grown = orthonormal_columns(&both);
        if grown.ncols() == basis.ncols() {
            break;
        }
        basis = grown;
    }
    basis
}

/// Relative size below which a singular value counts as zero.
pub(super) const RANK_TOLERANCE: f64 = 1e-10;

/// An orthonormal basis of the column space of `m` (left singular vectors
/// of the singular values above the tolerance).
pub(super) fn orthonormal_columns(m: &DMatrix<f64>) -> DMatrix<f64> {
    if m.ncols() == 0 {
        return DMatrix::zeros(m.nrows(), 0);
    }
    let svd = m.clone().svd(true, false);
    let top = svd.singular_values.max();
    let u = svd.u.expect("asked for U");
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| top > 0.0 && svd.singular_values[i] > RANK_TOLERANCE * top)
        .collect();
    DMatrix::from_fn(m.nrows(), keep.len(), |i, j| u[(i, keep[j])])
}

/// The number of singular values of `m` above the tolerance (relative to 1:
/// the rows are selections of an orthonormal basis).
pub(super) fn numerical_rank(m: &DMatrix<f64>) -> usize {
    if m.ncols() == 0 || m.nrows() == 0 {
        return 0;
    }
    m.clone()
        .svd(false, false)
        .singular_values
        .iter()
        .filter(|&&s| s > RANK_TOLERANCE.sqrt())
        .count()
}
