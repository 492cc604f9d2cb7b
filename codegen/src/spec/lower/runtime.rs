//! What a spec gives at run time (issue 20): `[model] runtime`, `time_varying`,
//! `pattern_a`, `pattern_b`, `[cost] runtime` and `reference`, checked against
//! the rest of the spec.

use std::ops::Range;

use toml::Spanned;

use crate::error::SpecError;
use crate::spec::file::{ModelKind, SpecFile, WeightEntry};
use crate::spec::model::runtime_entries;
use crate::spec::problem::Runtime;

use super::Source;
use super::model::LoweredModel;

impl Source<'_> {
    /// `[model] runtime`, `time_varying`, `pattern_a`, `pattern_b`,
    /// `[cost] runtime` and `reference`, checked against the rest of the spec.
    pub(super) fn runtime(&self, s: &SpecFile, model: &LoweredModel) -> Result<Runtime, SpecError> {
        let m = &s.model;
        let mut rt = Runtime {
            axis_nx: model.written.nx(),
            axis_nu: model.written.nu(),
            nominal_a: model.written.a.clone(),
            nominal_b: model.written.b.clone(),
            ..Runtime::default()
        };
        for (key, span) in self.keys("model.runtime", &m.runtime, &["a", "b"])? {
            match key.as_str() {
                "a" => rt.a = true,
                _ => rt.b = true,
            }
            if *m.kind.get_ref() == ModelKind::Continuous {
                return Err(self.error_at(
                    "model.runtime",
                    span,
                    format!(
                        "a run-time `{key}` is discrete (the solver cannot discretise at run time); \
                         expected kind = \"discrete\" with `a` and `b` already sampled"
                    ),
                ));
            }
        }
        if let Some(tv) = &m.time_varying {
            rt.time_varying = *tv.get_ref();
            if rt.time_varying && !rt.model() {
                return Err(self.error_at(
                    "model.time_varying",
                    tv.span(),
                    "a time-varying model needs a run-time matrix; expected \
                     runtime = [\"a\"], [\"b\"] or [\"a\", \"b\"] in [model], or time_varying = false",
                ));
            }
        }
        let (n, nu) = (rt.axis_nx, rt.axis_nu);
        for (key, spec, runtime, nominal, cols) in [
            ("pattern_a", &m.pattern_a, rt.a, &model.written.a, n),
            ("pattern_b", &m.pattern_b, rt.b, &model.written.b, nu),
        ] {
            let mut pattern: Vec<bool> = nominal.transpose().iter().map(|&x| x != 0.0).collect();
            if let Some(spec) = spec {
                let field = format!("model.{key}");
                let which = &key[8..];
                if !runtime {
                    return Err(self.error_at(
                        &field,
                        spec.span(),
                        format!(
                            "a pattern is for a run-time matrix; expected `{which}` in `model.runtime`, or no `{key}`"
                        ),
                    ));
                }
                let p = self.matrix(&field, spec)?;
                if p.nrows() != n || p.ncols() != cols {
                    return Err(self.error_at(
                        &field,
                        spec.span(),
                        format!(
                            "expected {n}x{cols} (the shape of `{which}`), found {}x{}",
                            p.nrows(),
                            p.ncols()
                        ),
                    ));
                }
                for (i, row) in spec.get_ref().iter().enumerate() {
                    for (j, x) in row.get_ref().iter().enumerate() {
                        let v = *x.get_ref();
                        if v != 0.0 && v != 1.0 {
                            return Err(self.error_at(
                                format!("{field}[{i}][{j}]"),
                                x.span(),
                                format!(
                                    "expected 0 or 1 (1: may be non-zero at run time), found {v}"
                                ),
                            ));
                        }
                        pattern[i * cols + j] |= v == 1.0;
                    }
                }
            }
            if key == "pattern_a" {
                rt.pattern_a = pattern;
            } else {
                rt.pattern_b = pattern;
            }
        }
        if rt.model() {
            let (a, b) = runtime_entries(&model.written, &rt, m.input_rate, model.vars.axes);
            rt.a_entries = a;
            rt.b_entries = b;
        }
        let c = &s.cost;
        for (key, span) in self.keys("cost.runtime", &c.runtime, &["q", "r", "qf"])? {
            let weight = match key.as_str() {
                "q" => Some(&c.q),
                "r" => Some(&c.r),
                _ => c.qf.as_ref(),
            };
            let Some(weight) = weight else {
                return Err(self.error_at(
                    "cost.runtime",
                    span,
                    "`qf` at run time needs a terminal weight of its own; expected `qf` in [cost] \
                     (without it the terminal weight is `q`, run-time with it)",
                ));
            };
            if weight
                .get_ref()
                .iter()
                .any(|e| matches!(e.get_ref(), WeightEntry::Row(_)))
            {
                return Err(self.error_at(
                    format!("cost.{key}"),
                    weight.span(),
                    format!(
                        "a run-time weight is diagonal; expected `{key}` as a list of diagonal entries"
                    ),
                ));
            }
            match key.as_str() {
                "q" => rt.q = true,
                "r" => rt.r = true,
                _ => rt.qf = true,
            }
        }
        // qf defaults to q: a run-time q is the terminal weight too.
        rt.qf_follows_q = rt.q && c.qf.is_none();
        if let Some(reference) = &c.reference {
            match reference.get_ref().as_str() {
                "per_solve" => {}
                "per_stage" => {
                    if !c.tracking {
                        return Err(self.error_at(
                            "cost.reference",
                            reference.span(),
                            "a per-stage reference is a target per stage of the tracking cost; \
                             expected tracking = true (the default), or no `reference`",
                        ));
                    }
                    rt.per_stage_reference = true;
                }
                other => {
                    return Err(self.error_at(
                        "cost.reference",
                        reference.span(),
                        format!("expected \"per_stage\" or \"per_solve\", found {other:?}"),
                    ));
                }
            }
        }
        Ok(rt)
    }

    /// The distinct keys of a `runtime` list, each one of `allowed`.
    pub(super) fn keys(
        &self,
        field: &str,
        list: &Option<Spanned<Vec<Spanned<String>>>>,
        allowed: &[&str],
    ) -> Result<Vec<(String, Range<usize>)>, SpecError> {
        let mut out: Vec<(String, Range<usize>)> = Vec::new();
        for (i, key) in list.iter().flat_map(|l| l.get_ref()).enumerate() {
            let k = key.get_ref();
            if !allowed.contains(&k.as_str()) {
                let names: Vec<String> = allowed.iter().map(|a| format!("\"{a}\"")).collect();
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    key.span(),
                    format!("expected one of {}, found {k:?}", names.join(", ")),
                ));
            }
            if out.iter().any(|(o, _)| o == k) {
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    key.span(),
                    format!("`{k}` appears twice; expected each matrix once"),
                ));
            }
            out.push((k.clone(), key.span()));
        }
        Ok(out)
    }
}
