//! The `[cost]` section: the weights `q`, `r` and `qf` of one axis, each a
//! diagonal or a full symmetric matrix, Q and Qf semi-definite and R definite.

use std::ops::Range;

use nalgebra::{DMatrix, SymmetricEigen};
use toml::Spanned;

use crate::error::SpecError;
use crate::spec::file::{CostSpec, WeightEntry, WeightSpec};

use super::Source;
use super::model::LoweredModel;

/// The weights of one axis.
pub(super) struct Cost {
    pub(super) q: DMatrix<f64>,
    pub(super) r: DMatrix<f64>,
    pub(super) qf: DMatrix<f64>,
}

/// A weight read from the file; the spans of its entries when it was a diagonal.
pub(super) struct Weight {
    pub(super) matrix: DMatrix<f64>,
    pub(super) diagonal_spans: Option<Vec<Range<usize>>>,
}

impl Source<'_> {
    pub(super) fn cost(&self, c: &CostSpec, model: &LoweredModel) -> Result<Cost, SpecError> {
        let states = format!("state of one axis: {}", model.vars.axis_states.join(", "));
        let inputs = format!(
            "{} of one axis: {}",
            model.vars.input_word,
            model.vars.axis_inputs.join(", ")
        );
        let (nx, nu) = (model.axis.nx(), model.axis.nu());
        let q = self.weight("cost.q", &c.q, nx, &states)?;
        self.require_definite("cost.q", &c.q, &q, false)?;
        let r = self.weight("cost.r", &c.r, nu, &inputs)?;
        self.require_definite("cost.r", &c.r, &r, true)?;
        let qf = match &c.qf {
            Some(spec) => {
                let qf = self.weight("cost.qf", spec, nx, &states)?;
                self.require_definite("cost.qf", spec, &qf, false)?;
                qf.matrix
            }
            None => q.matrix.clone(),
        };
        Ok(Cost {
            q: q.matrix,
            r: r.matrix,
            qf,
        })
    }

    /// `n` finite diagonal entries, or a finite symmetric `n`x`n` matrix.
    pub(super) fn weight(
        &self,
        field: &str,
        w: &WeightSpec,
        n: usize,
        per: &str,
    ) -> Result<Weight, SpecError> {
        let entries = w.get_ref();
        let shape = format!("{n} diagonal entries (one per {per}) or a {n}x{n} matrix");
        let numbers = entries
            .iter()
            .filter(|e| matches!(e.get_ref(), WeightEntry::Number(_)))
            .count();
        if numbers != 0 && numbers != entries.len() {
            return Err(self.error_at(
                field,
                w.span(),
                format!("expected {shape}, found a mix of numbers and rows"),
            ));
        }
        if entries.len() != n {
            let found = if numbers == 0 && !entries.is_empty() {
                "rows"
            } else {
                "entries"
            };
            return Err(self.error_at(
                field,
                w.span(),
                format!("expected {shape}, found {} {found}", entries.len()),
            ));
        }
        let mut matrix = DMatrix::zeros(n, n);
        let mut diagonal_spans = Vec::new();
        for (i, entry) in entries.iter().enumerate() {
            match entry.get_ref() {
                WeightEntry::Number(x) => {
                    matrix[(i, i)] =
                        self.finite(&format!("{field}[{i}]"), &Spanned::new(entry.span(), *x))?;
                    diagonal_spans.push(entry.span());
                }
                WeightEntry::Row(row) => {
                    if row.len() != n {
                        return Err(self.error_at(
                            format!("{field}[{i}]"),
                            entry.span(),
                            format!(
                                "expected {n} entries (a row of a {n}x{n} matrix), found {}",
                                row.len()
                            ),
                        ));
                    }
                    for (j, x) in row.iter().enumerate() {
                        matrix[(i, j)] = self.finite(&format!("{field}[{i}][{j}]"), x)?;
                    }
                }
            }
        }
        let tolerance = 1e-12 * (1.0 + matrix.amax());
        for i in 0..n {
            for j in 0..i {
                let (upper, lower) = (matrix[(j, i)], matrix[(i, j)]);
                if (upper - lower).abs() > tolerance {
                    let span = match entries[i].get_ref() {
                        WeightEntry::Row(row) => row[j].span(),
                        WeightEntry::Number(_) => entries[i].span(),
                    };
                    return Err(self.error_at(
                        format!("{field}[{i}][{j}]"),
                        span,
                        format!(
                            "expected a symmetric matrix: [{i}][{j}] is {lower} \
                             but [{j}][{i}] is {upper}"
                        ),
                    ));
                }
            }
        }
        Ok(Weight {
            matrix,
            diagonal_spans: (numbers == n).then_some(diagonal_spans),
        })
    }

    /// Positive semi-definite (`strict == false`, Q) or positive definite (R).
    pub(super) fn require_definite(
        &self,
        field: &str,
        spec: &WeightSpec,
        w: &Weight,
        strict: bool,
    ) -> Result<(), SpecError> {
        let m = &w.matrix;
        let what = if strict {
            "positive definite"
        } else {
            "positive semi-definite"
        };
        if let Some(spans) = &w.diagonal_spans {
            for (i, span) in spans.iter().enumerate() {
                let d = m[(i, i)];
                if d < 0.0 || (strict && d <= 0.0) {
                    let sign = if strict { "positive" } else { "non-negative" };
                    return Err(self.error_at(
                        format!("{field}[{i}]"),
                        span.clone(),
                        format!("expected a {sign} diagonal entry (a {what} weight), found {d}"),
                    ));
                }
            }
            return Ok(());
        }
        let tolerance = 1e-12 * m.amax();
        match SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000).map(|e| e.eigenvalues.min())
        {
            Some(l) if l > tolerance || (!strict && l >= -tolerance) => Ok(()),
            Some(l) => Err(self.error_at(
                field,
                spec.span(),
                format!("expected a {what} matrix; its smallest eigenvalue is {l:.3e}"),
            )),
            None => Err(self.error_at(
                field,
                spec.span(),
                format!("expected a {what} matrix; its eigenvalues could not be computed"),
            )),
        }
    }
}
