//! The `[model]` section: the matrices (finite, bounded), their discretisation
//! by zero-order hold, the input-rate form, the stacking of identical axes, and
//! the variables' names that every later section refers to.

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::DMatrix;
use toml::Spanned;

use crate::error::SpecError;
use crate::spec::file::{MatrixSpec, ModelKind, ModelSpec};
use crate::spec::model::{input_rate, stack_axes, zero_order_hold};
use crate::spec::names;
use crate::spec::problem::{DiscreteModel, Var};

use super::Source;

/// Most identical axes stacked.
pub(super) const MAX_AXES: usize = 16;
/// Most states, and most inputs, of the model (one axis and stacked).
pub(super) const MAX_VARIABLES: usize = 256;
/// Zero-order hold: `||A dt||` and `||B dt||` (induced 1-norms) at most
/// these, so `exp([A B; 0 0] dt)` stays finite and its scaling and squaring short.
pub(super) const MAX_A_DT_NORM: f64 = 500.0;
pub(super) const MAX_B_DT_NORM: f64 = 1e6;

/// The model after discretisation, input-rate augmentation and stacking.
pub(super) struct LoweredModel {
    /// One axis as written (discretised, before the input-rate form): the
    /// nominal values of a run-time `a` and `b`.
    pub(super) written: DiscreteModel,
    /// One axis.
    pub(super) axis: DiscreteModel,
    /// All axes, block-diagonal.
    pub(super) stacked: DiscreteModel,
    pub(super) vars: Variables,
}

/// The stacked model's variable names, and what a name in the spec means.
///
/// `p_x` names one variable; when the axes are suffixed, the axis-level `p`
/// names every axis's copy. In input-rate form the applied input `u` is a
/// state and the decision is `du`.
pub(super) struct Variables {
    /// Full state names, in state order.
    pub(super) states: Vec<String>,
    /// Full decision names, in input order.
    pub(super) inputs: Vec<String>,
    /// The names of one axis.
    pub(super) axis_states: Vec<String>,
    pub(super) axis_inputs: Vec<String>,
    pub(super) axes: usize,
    /// Whether full names carry an `_<axis>` suffix.
    pub(super) suffixed: bool,
    /// What a decision is called in messages.
    pub(super) input_word: &'static str,
}

/// What a list of names must look like.
#[derive(Debug, Clone, Copy)]
pub(super) enum NameRule {
    /// A variable: becomes (part of) a symbol on its own.
    Variable,
    /// An axis name: only ever a suffix, so it may start with a digit.
    Suffix,
}

impl Source<'_> {
    pub(super) fn model(&self, m: &ModelSpec) -> Result<LoweredModel, SpecError> {
        let a = self.matrix("model.a", &m.a)?;
        let n = a.nrows();
        if a.ncols() != n {
            return Err(self.error_at(
                "model.a",
                m.a.span(),
                format!(
                    "expected a square matrix (one row and one column per state), found {n}x{}",
                    a.ncols()
                ),
            ));
        }
        let b = self.matrix("model.b", &m.b)?;
        if b.nrows() != n {
            return Err(self.error_at(
                "model.b",
                m.b.span(),
                format!(
                    "expected {n} rows (one per state, like `a`), found {}",
                    b.nrows()
                ),
            ));
        }
        let c = match &m.c {
            Some(spec) => {
                let c = self.matrix("model.c", spec)?;
                if c.ncols() != n {
                    return Err(self.error_at(
                        "model.c",
                        spec.span(),
                        format!("expected {n} columns (one per state), found {}", c.ncols()),
                    ));
                }
                c
            }
            None => DMatrix::from_fn(1, n, |_, j| if j == 0 { 1.0 } else { 0.0 }),
        };
        let nu = b.ncols();
        let (a, b) = self.discretise(m, a, b)?;
        let mut axis = DiscreteModel { a, b, c };
        let written = axis.clone();
        if m.input_rate {
            axis = input_rate(&axis);
        }

        let axes = *m.axes.get_ref();
        if !(1..=MAX_AXES).contains(&axes) {
            return Err(self.error_at(
                "model.axes",
                m.axes.span(),
                format!("expected 1 to {MAX_AXES} axes, found {axes}"),
            ));
        }
        if axis.nx() * axes > MAX_VARIABLES || axis.nu() * axes > MAX_VARIABLES {
            return Err(self.error_at(
                "model.axes",
                m.axes.span(),
                format!(
                    "{axes} axes of {} states and {} inputs give too large a model; \
                     expected at most {MAX_VARIABLES} states and {MAX_VARIABLES} inputs in all",
                    axis.nx(),
                    axis.nu()
                ),
            ));
        }
        let vars = self.variables(m, n, nu, axes)?;
        let stacked = stack_axes(&axis, axes);
        Ok(LoweredModel {
            written,
            axis,
            stacked,
            vars,
        })
    }

    /// A finite, rectangular, non-empty matrix of bounded size.
    pub(super) fn matrix(&self, field: &str, m: &MatrixSpec) -> Result<DMatrix<f64>, SpecError> {
        let rows = m.get_ref();
        let ncols = rows.first().map_or(0, |r| r.get_ref().len());
        if ncols == 0 {
            return Err(self.error_at(
                field,
                m.span(),
                "expected a non-empty matrix: an array of rows, each an array of numbers",
            ));
        }
        if rows.len() > MAX_VARIABLES || ncols > MAX_VARIABLES {
            return Err(self.error_at(
                field,
                m.span(),
                format!(
                    "expected at most {MAX_VARIABLES} rows and columns, found {}x{ncols}",
                    rows.len()
                ),
            ));
        }
        for (i, row) in rows.iter().enumerate() {
            let entries = row.get_ref();
            if entries.len() != ncols {
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    row.span(),
                    format!(
                        "expected {ncols} entries like row 0, found {}",
                        entries.len()
                    ),
                ));
            }
            for (j, x) in entries.iter().enumerate() {
                self.finite(&format!("{field}[{i}][{j}]"), x)?;
            }
        }
        Ok(DMatrix::from_fn(rows.len(), ncols, |i, j| {
            *rows[i].get_ref()[j].get_ref()
        }))
    }

    pub(super) fn finite(&self, field: &str, x: &Spanned<f64>) -> Result<f64, SpecError> {
        let v = *x.get_ref();
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error_at(
                field,
                x.span(),
                format!("expected a finite number, found {v}"),
            ))
        }
    }

    /// Continuous models by zero-order hold over `dt`; discrete ones as written.
    pub(super) fn discretise(
        &self,
        m: &ModelSpec,
        a: DMatrix<f64>,
        b: DMatrix<f64>,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>), SpecError> {
        let dt = match (*m.kind.get_ref(), &m.dt) {
            (ModelKind::Discrete, None) => return Ok((a, b)),
            (ModelKind::Discrete, Some(dt)) => {
                return Err(self.error_at(
                    "model.dt",
                    dt.span(),
                    "expected no `dt` for a discrete model (it is already sampled), \
                     or kind = \"continuous\"",
                ));
            }
            (ModelKind::Continuous, None) => {
                return Err(self.error_at(
                    "model.dt",
                    m.kind.span(),
                    "missing; expected the sample time `dt` in seconds for a continuous model",
                ));
            }
            (ModelKind::Continuous, Some(dt)) => dt,
        };
        let h = *dt.get_ref();
        if !(h.is_finite() && h > 0.0) {
            return Err(self.error_at(
                "model.dt",
                dt.span(),
                format!("expected a positive, finite sample time in seconds, found {h}"),
            ));
        }
        for (key, span, matrix, limit) in [
            ("a", m.a.span(), &a, MAX_A_DT_NORM),
            ("b", m.b.span(), &b, MAX_B_DT_NORM),
        ] {
            let norm = induced_one_norm(matrix) * h;
            if norm > limit {
                return Err(self.error_at(
                    format!("model.{key}"),
                    span,
                    format!(
                        "`{key} * dt` is too large to discretise (1-norm {norm:.3e}); \
                         expected at most {limit}: a shorter `dt` or a slower model"
                    ),
                ));
            }
        }
        let (ad, bd) = zero_order_hold(&a, &b, h);
        if ad.iter().chain(bd.iter()).any(|x| !x.is_finite()) {
            return Err(self.error_at(
                "model.dt",
                dt.span(),
                "the zero-order hold gives non-finite numbers; \
                 expected a model and `dt` whose matrix exponential is finite",
            ));
        }
        Ok((ad, bd))
    }

    /// Names of one axis, their suffixed full names, and the check that no
    /// name a spec may use stands for two things.
    pub(super) fn variables(
        &self,
        m: &ModelSpec,
        n: usize,
        nu: usize,
        axes: usize,
    ) -> Result<Variables, SpecError> {
        let states = match &m.states {
            Some(list) => self.names("model.states", list, n, "row of `a`", NameRule::Variable)?,
            None => (1..=n).map(|i| format!("x{i}")).collect(),
        };
        let inputs = match &m.inputs {
            Some(list) => self.names(
                "model.inputs",
                list,
                nu,
                "column of `b`",
                NameRule::Variable,
            )?,
            None => (1..=nu).map(|i| format!("u{i}")).collect(),
        };
        let suffixed = axes > 1 || m.axis_names.is_some();
        let suffixes = match &m.axis_names {
            Some(list) => self.names("model.axis_names", list, axes, "axis", NameRule::Suffix)?,
            None => default_axis_names(axes),
        };

        // Every name with what it stands for, and the field to blame for a clash.
        let mut taken: BTreeMap<String, String> = BTreeMap::new();
        let mut claim =
            |name: String, what: String, field: &str, span: Range<usize>| match taken.get(&name) {
                Some(before) => Err(self.error_at(
                    field,
                    span,
                    format!(
                        "the name `{name}` would stand for both {before} and {what}; \
                         expected distinct names"
                    ),
                )),
                None => {
                    taken.insert(name, what);
                    Ok(())
                }
            };
        let span_of =
            |list: &Option<Spanned<Vec<String>>>| list.as_ref().map_or(0..0, |l| l.span());

        let mut axis_states = states.clone();
        let mut axis_inputs = inputs.clone();
        if m.input_rate {
            axis_states.extend(inputs.iter().cloned());
            axis_inputs = inputs.iter().map(|u| format!("d{u}")).collect();
        }
        for s in &states {
            claim(
                s.clone(),
                format!("state `{s}`"),
                "model.states",
                span_of(&m.states),
            )?;
        }
        for u in &inputs {
            let what = if m.input_rate {
                format!("the applied input `{u}` (a state in input-rate form)")
            } else {
                format!("input `{u}`")
            };
            claim(u.clone(), what, "model.inputs", span_of(&m.inputs))?;
        }
        if m.input_rate {
            for (u, du) in inputs.iter().zip(&axis_inputs) {
                let what = format!("the change `{du}` of input `{u}`");
                claim(du.clone(), what, "model.inputs", span_of(&m.inputs))?;
            }
        }

        let suffix_all = |names: &[String]| -> Vec<String> {
            if suffixed {
                suffixes
                    .iter()
                    .flat_map(|sfx| names.iter().map(move |nm| format!("{nm}_{sfx}")))
                    .collect()
            } else {
                names.to_vec()
            }
        };
        let full_states = suffix_all(&axis_states);
        let full_inputs = suffix_all(&axis_inputs);
        if suffixed {
            let (field, span) = match &m.axis_names {
                Some(list) => ("model.axis_names", list.span()),
                None => ("model.states", span_of(&m.states)),
            };
            for sfx in &suffixes {
                for name in axis_states.iter().chain(&axis_inputs) {
                    let what = format!("`{name}` of axis `{sfx}`");
                    claim(format!("{name}_{sfx}"), what, field, span.clone())?;
                }
            }
        }

        Ok(Variables {
            states: full_states,
            inputs: full_inputs,
            axis_states,
            axis_inputs,
            axes,
            suffixed,
            input_word: if m.input_rate {
                "input change"
            } else {
                "input"
            },
        })
    }

    /// A list of `n` distinct names that follow `rule`.
    pub(super) fn names(
        &self,
        field: &str,
        list: &Spanned<Vec<String>>,
        n: usize,
        per: &str,
        rule: NameRule,
    ) -> Result<Vec<String>, SpecError> {
        let values = list.get_ref();
        if values.len() != n {
            return Err(self.error_at(
                field,
                list.span(),
                format!("expected {n} names (one per {per}), found {}", values.len()),
            ));
        }
        for (i, name) in values.iter().enumerate() {
            let (valid, expected) = match rule {
                NameRule::Variable => (
                    is_identifier(name),
                    "a lower-case identifier (letters, digits, `_`, starting with a letter, \
                     not a Rust or C keyword)",
                ),
                NameRule::Suffix => (
                    !name.is_empty()
                        && name
                            .chars()
                            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'),
                    "a suffix of lower-case letters, digits and `_`",
                ),
            };
            if !valid {
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    list.span(),
                    format!("expected {expected}, found {name:?}"),
                ));
            }
            if let (NameRule::Variable, Some(why)) = (rule, names::keyword(name)) {
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    list.span(),
                    format!(
                        "{name:?} is {why}; expected another name (names become \
                         symbols of the emitted Rust and C)"
                    ),
                ));
            }
            if values[..i].contains(name) {
                return Err(self.error_at(
                    format!("{field}[{i}]"),
                    list.span(),
                    format!("`{name}` appears twice; expected distinct names"),
                ));
            }
        }
        Ok(values.clone())
    }
}

impl Variables {
    /// What a name in the spec stands for: a full name one variable, an
    /// axis-level name (when axes are suffixed) every axis's copy.
    pub(super) fn resolve(&self, name: &str) -> Vec<(Var, String)> {
        if let Some(i) = self.states.iter().position(|s| s == name) {
            return vec![(Var::State(i), name.to_string())];
        }
        if let Some(j) = self.inputs.iter().position(|s| s == name) {
            return vec![(Var::Input(j), name.to_string())];
        }
        if !self.suffixed {
            return Vec::new();
        }
        let (nx, nu) = (self.axis_states.len(), self.axis_inputs.len());
        if let Some(i) = self.axis_states.iter().position(|s| s == name) {
            return (0..self.axes)
                .map(|ax| (Var::State(ax * nx + i), self.states[ax * nx + i].clone()))
                .collect();
        }
        if let Some(j) = self.axis_inputs.iter().position(|s| s == name) {
            return (0..self.axes)
                .map(|ax| (Var::Input(ax * nu + j), self.inputs[ax * nu + j].clone()))
                .collect();
        }
        Vec::new()
    }

    /// The names [`Variables::resolve`] knows, for messages.
    pub(super) fn known(&self) -> String {
        let mut text = format!(
            "a state ({}) or an {} ({})",
            self.states.join(", "),
            self.input_word,
            self.inputs.join(", ")
        );
        if self.suffixed {
            let every: Vec<_> = self
                .axis_states
                .iter()
                .chain(&self.axis_inputs)
                .cloned()
                .collect();
            text += &format!(", or a name for every axis ({})", every.join(", "));
        }
        text
    }
}

/// Default axis suffixes: x, y, z, w, then a4, a5, ...
pub(super) fn default_axis_names(axes: usize) -> Vec<String> {
    (0..axes)
        .map(|i| match ["x", "y", "z", "w"].get(i) {
            Some(s) => s.to_string(),
            None => format!("a{i}"),
        })
        .collect()
}

/// A lower-case identifier (keywords are checked apart, with their own message).
pub(super) fn is_identifier(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// Largest column sum of absolute values.
pub(super) fn induced_one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}
