//! The `[[boxes]]` section: bounds on named variables, fixed or given at run
//! time, hard or soft, lowered to rows `±v <= ±bound`; the hard ones are kept to
//! check overlaps and the terminal equalities against. Also the `on` field's
//! names, which polytopes and the terminal share.

use std::ops::Range;

use toml::Spanned;

use crate::error::SpecError;
use crate::spec::file::{BoundSpec, BoxSpec, Names, SoftSpec};
use crate::spec::problem::{BoundSlot, RowTemplate, Softness, StageSet, Value, Var};

use super::Source;
use super::model::Variables;

/// A bound of a box as written.
#[derive(Debug, Clone, Copy)]
pub(super) enum Bound {
    Fixed(f64),
    Runtime,
}

/// A hard bound fixed in the spec (infinite where absent or given at run time),
/// kept to check other hard boxes and the terminal equalities against.
pub(super) struct HardBound {
    pub(super) var: Var,
    pub(super) lower: f64,
    pub(super) upper: f64,
    /// Index in `boxes`.
    pub(super) origin: usize,
}

#[derive(Default)]
pub(super) struct LoweredBoxes {
    pub(super) rows: Vec<RowTemplate>,
    pub(super) bound_slots: Vec<BoundSlot>,
    pub(super) hard: Vec<HardBound>,
}

impl Source<'_> {
    pub(super) fn boxes(
        &self,
        specs: &[BoxSpec],
        vars: &Variables,
    ) -> Result<LoweredBoxes, SpecError> {
        let mut out = LoweredBoxes::default();
        for (index, spec) in specs.iter().enumerate() {
            let field = format!("boxes[{index}]");
            let soft = self.softness(&field, spec.soft.as_ref())?;
            let lower = self.bound(&field, "lower", spec.lower.as_ref())?;
            let upper = self.bound(&field, "upper", spec.upper.as_ref())?;
            self.check_interval(&field, spec, lower, upper, soft.is_some())?;
            let (names, listed) = names_of(spec.on.get_ref());
            let targets =
                self.targets(&format!("{field}.on"), &names, listed, spec.on.span(), vars)?;
            for (var, name) in targets {
                for (upper_side, bound) in [(false, lower), (true, upper)] {
                    if let Some(bound) = bound {
                        out.push_bound_row(var, &name, upper_side, bound, soft);
                    }
                }
                if soft.is_none() {
                    let fixed = |b: Option<Bound>, absent: f64| match b {
                        Some(Bound::Fixed(x)) => x,
                        _ => absent,
                    };
                    let hard = HardBound {
                        var,
                        lower: fixed(lower, f64::NEG_INFINITY),
                        upper: fixed(upper, f64::INFINITY),
                        origin: index,
                    };
                    self.check_hard_overlap(&field, spec, &name, &hard, &out.hard)?;
                    out.hard.push(hard);
                }
            }
        }
        Ok(out)
    }

    pub(super) fn bound(
        &self,
        field: &str,
        which: &str,
        bound: Option<&Spanned<BoundSpec>>,
    ) -> Result<Option<Bound>, SpecError> {
        let Some(b) = bound else { return Ok(None) };
        let field = format!("{field}.{which}");
        match b.get_ref() {
            BoundSpec::Fixed(x) if x.is_finite() => Ok(Some(Bound::Fixed(*x))),
            BoundSpec::Fixed(x) => Err(self.error_at(
                field,
                b.span(),
                format!(
                    "expected a finite number or \"runtime\", found {x} \
                     (leave `{which}` out for no bound)"
                ),
            )),
            BoundSpec::Named(n) if n == "runtime" => Ok(Some(Bound::Runtime)),
            BoundSpec::Named(n) => Err(self.error_at(
                field,
                b.span(),
                format!("expected a number or \"runtime\", found {n:?}"),
            )),
        }
    }

    /// At least one side; fixed sides in order, and a hard box with an interior.
    pub(super) fn check_interval(
        &self,
        field: &str,
        spec: &BoxSpec,
        lower: Option<Bound>,
        upper: Option<Bound>,
        soft: bool,
    ) -> Result<(), SpecError> {
        if lower.is_none() && upper.is_none() {
            return Err(self.error_at(
                field.to_string(),
                spec.on.span(),
                "expected `lower`, `upper` or both",
            ));
        }
        if let (Some(Bound::Fixed(l)), Some(Bound::Fixed(u))) = (lower, upper) {
            let span = spec.lower.as_ref().map_or(0..0, |b| b.span());
            if l > u {
                return Err(self.error_at(
                    format!("{field}.lower"),
                    span,
                    format!("lower bound {l} is above upper bound {u}; expected lower <= upper"),
                ));
            }
            if l == u && !soft {
                return Err(self.error_at(
                    format!("{field}.lower"),
                    span,
                    format!(
                        "a hard box with lower = upper = {l} leaves no interior for the barrier; \
                         expected lower < upper (or a soft box)"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Hard boxes on one variable must leave an interior together.
    pub(super) fn check_hard_overlap(
        &self,
        field: &str,
        spec: &BoxSpec,
        name: &str,
        new: &HardBound,
        earlier: &[HardBound],
    ) -> Result<(), SpecError> {
        let mut lower = new.lower;
        let mut upper = new.upper;
        for h in earlier.iter().filter(|h| h.var == new.var) {
            lower = lower.max(h.lower);
            upper = upper.min(h.upper);
            if lower >= upper {
                return Err(self.error_at(
                    format!("{field}.on"),
                    spec.on.span(),
                    format!(
                        "the hard bounds on `{name}` of boxes[{}] and {field} leave no interior \
                         ({lower} <= {name} <= {upper}); expected hard boxes that overlap",
                        h.origin
                    ),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn softness(
        &self,
        field: &str,
        soft: Option<&Spanned<SoftSpec>>,
    ) -> Result<Option<Softness>, SpecError> {
        let Some(spec) = soft else { return Ok(None) };
        let s = spec.get_ref();
        let (rho1, rho2) = (*s.rho1.get_ref(), *s.rho2.get_ref());
        for (key, rho) in [("rho1", &s.rho1), ("rho2", &s.rho2)] {
            let value = *rho.get_ref();
            if !(value.is_finite() && value >= 0.0) {
                return Err(self.error_at(
                    format!("{field}.soft.{key}"),
                    rho.span(),
                    format!("expected a finite, non-negative penalty, found {value}"),
                ));
            }
        }
        if rho1 == 0.0 && rho2 == 0.0 {
            return Err(self.error_at(
                format!("{field}.soft"),
                spec.span(),
                "expected a positive rho1 or rho2 (both zero would leave the row unconstrained)",
            ));
        }
        Ok(Some(Softness { rho1, rho2 }))
    }

    /// The variables named in an `on` field, each once.
    pub(super) fn targets(
        &self,
        field: &str,
        names: &[String],
        listed: bool,
        span: Range<usize>,
        vars: &Variables,
    ) -> Result<Vec<(Var, String)>, SpecError> {
        if names.is_empty() {
            return Err(self.error_at(field, span, "expected at least one variable name"));
        }
        let mut out: Vec<(Var, String)> = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let item = if listed {
                format!("{field}[{i}]")
            } else {
                field.to_string()
            };
            let resolved = vars.resolve(name);
            if resolved.is_empty() {
                return Err(self.error_at(
                    item,
                    span,
                    format!("unknown variable {name:?}; expected {}", vars.known()),
                ));
            }
            for (var, full) in resolved {
                if out.iter().any(|(v, _)| *v == var) {
                    return Err(self.error_at(
                        item,
                        span,
                        format!("`{full}` is named twice; expected each variable once"),
                    ));
                }
                out.push((var, full));
            }
        }
        Ok(out)
    }
}

impl LoweredBoxes {
    /// One side of a box as a row `±v <= ±bound`, its bound a slot when given at run time.
    pub(super) fn push_bound_row(
        &mut self,
        var: Var,
        name: &str,
        upper: bool,
        bound: Bound,
        soft: Option<Softness>,
    ) {
        let side = if upper { "upper" } else { "lower" };
        let label = format!("{side} bound on {name}");
        let sign = if upper { 1.0 } else { -1.0 };
        let rhs = match bound {
            Bound::Fixed(x) => Value::Fixed(sign * x),
            Bound::Runtime => {
                self.bound_slots.push(BoundSlot {
                    label: label.clone(),
                    var,
                    upper,
                });
                Value::Bound {
                    slot: self.bound_slots.len() - 1,
                    negate: !upper,
                }
            }
        };
        let stages = match var {
            Var::State(_) => StageSet::States,
            Var::Input(_) => StageSet::Inputs,
        };
        self.rows.push(RowTemplate {
            terms: vec![(var, Value::Fixed(sign))],
            rhs,
            soft,
            label,
            stages,
        });
    }
}

/// The names of an `on` field, and whether they were written as a list.
pub(super) fn names_of(on: &Names) -> (Vec<String>, bool) {
    (on.to_vec(), matches!(on, Names::Many(_)))
}
