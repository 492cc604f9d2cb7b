//! The run-time model and weights of a params file: `a`, `b` (a matrix, or
//! one per stage), `pattern_a`, `pattern_b`, `q`, `r`, `qf`.

use nalgebra::{DMatrix, DVector};

use super::{FieldError, MatrixOrStages, ParamsFile, count};
use crate::instance::params::Params;
use crate::spec::problem::{ModelMatrix, Problem};

/// `a`, `b`, `pattern_a`, `pattern_b`, `q`, `r`, `qf` of the file.
pub(super) fn runtime_from_file(
    problem: &Problem,
    f: &ParamsFile,
    params: &mut Params,
) -> Result<(), FieldError> {
    let rt = &problem.runtime;
    let t = problem.horizon;
    for (key, entry, pattern, m) in [
        ("a", &f.a, &f.pattern_a, ModelMatrix::A),
        ("b", &f.b, &f.pattern_b, ModelMatrix::B),
    ] {
        let (rows, cols) = (
            rt.axis_nx,
            if m == ModelMatrix::A {
                rt.axis_nx
            } else {
                rt.axis_nu
            },
        );
        if (entry.is_some() || pattern.is_some()) && !rt.has(m) {
            let field = if entry.is_some() {
                key.to_string()
            } else {
                format!("pattern_{key}")
            };
            return Err(FieldError::new(
                field,
                format!(
                    "the spec's `{key}` is fixed; expected no `{key}` here, or `\"{key}\"` in the spec's [model] runtime"
                ),
            ));
        }
        let matrix = |field: &str, v: &[Vec<f64>]| -> Result<DMatrix<f64>, FieldError> {
            if v.len() != rows {
                return Err(FieldError::new(
                    field,
                    format!("expected {rows} rows, found {}", v.len()),
                ));
            }
            if let Some(i) = v.iter().position(|r| r.len() != cols) {
                return Err(FieldError::new(
                    format!("{field}[{i}]"),
                    format!("expected {cols} entries, found {}", v[i].len()),
                ));
            }
            Ok(DMatrix::from_fn(rows, cols, |i, j| v[i][j]))
        };
        if let Some(p) = pattern {
            let field = format!("pattern_{key}");
            let p = matrix(&field, p)?;
            let spec = rt.pattern(m);
            for i in 0..rows {
                for j in 0..cols {
                    let v = p[(i, j)];
                    if v != 0.0 && v != 1.0 {
                        return Err(FieldError::new(
                            format!("{field}[{i}][{j}]"),
                            format!("expected 0 or 1, found {v}"),
                        ));
                    }
                    if v == 1.0 && !spec[i * cols + j] {
                        return Err(FieldError::new(
                            format!("{field}[{i}][{j}]"),
                            "outside the spec's pattern (the generated solver skips this entry); expected 0, or a 1 in the spec's `pattern_".to_string() + key + "`",
                        ));
                    }
                }
            }
        }
        let Some(entry) = entry else { continue };
        let list = match entry {
            MatrixOrStages::Matrix(v) => {
                if rt.time_varying {
                    return Err(FieldError::new(
                        key,
                        format!(
                            "the spec's model is time-varying; expected {{\"stages\": [...]}} with {t} matrices (k = 0..={})",
                            t - 1
                        ),
                    ));
                }
                vec![matrix(key, v)?]
            }
            MatrixOrStages::Stages { stages } => {
                let field = format!("{key}.stages");
                if !rt.time_varying {
                    return Err(FieldError::new(
                        field,
                        "the spec's model is one per solve; expected a matrix (or time_varying = true in [model])",
                    ));
                }
                if stages.len() != t {
                    return Err(FieldError::new(
                        field,
                        format!(
                            "expected {t} matrices (k = 0..={}), found {}",
                            t - 1,
                            stages.len()
                        ),
                    ));
                }
                stages
                    .iter()
                    .enumerate()
                    .map(|(k, v)| matrix(&format!("{field}[{k}]"), v))
                    .collect::<Result<_, _>>()?
            }
        };
        match m {
            ModelMatrix::A => params.a = list,
            ModelMatrix::B => params.b = list,
        }
    }
    for (key, entry, runtime, n) in [
        ("q", &f.q, rt.q, problem.axis_states()),
        ("r", &f.r, rt.r, problem.axis_inputs()),
        ("qf", &f.qf, rt.qf, problem.axis_states()),
    ] {
        let Some(v) = entry else { continue };
        if !runtime {
            return Err(FieldError::new(
                key,
                format!(
                    "the spec's `{key}` is fixed; expected no `{key}` here, or `\"{key}\"` in the spec's [cost] runtime"
                ),
            ));
        }
        if v.len() != n {
            return Err(FieldError::new(
                key,
                format!(
                    "expected {} (the diagonal of one axis), found {}",
                    count(n, "number"),
                    v.len()
                ),
            ));
        }
        let v = DVector::from_column_slice(v);
        match key {
            "q" => params.q = v,
            "r" => params.r = v,
            _ => params.qf = v,
        }
    }
    Ok(())
}
