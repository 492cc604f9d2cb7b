//! Validation and lowering: [`SpecFile`] -> [`Problem`].
//!
//! Every check returns a [`SpecError`] naming the field and, where the TOML
//! parser kept a span, its line and column. Nothing here panics on bad input.

use std::ops::Range;
use std::path::Path;

use nalgebra::DMatrix;
use toml::Spanned;

use crate::error::{Error, SpecError};
use crate::model::{block_diag, input_rate, stack_axes, zero_order_hold};
use crate::problem::{
    BoundSlot, DiscreteModel, PolytopeGroup, Problem, RowTemplate, Settings, Softness, StageSet,
    TerminalRow, Value, Var,
};
use crate::spec::{BoundSpec, ModelKind, SoftSpec, SpecFile, WeightSpec};

/// Read, parse and validate a spec file.
pub fn load(path: impl AsRef<Path>) -> Result<Problem, Error> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok(parse(&text, &path.display().to_string())?)
}

/// Parse and validate spec text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Problem, SpecError> {
    let ctx = Ctx { text, file };
    let spec: SpecFile = toml::from_str(text).map_err(|e| ctx.parse_error(&e))?;
    ctx.lower(&spec)
}

struct Ctx<'a> {
    text: &'a str,
    file: &'a str,
}

impl Ctx<'_> {
    fn line_col(&self, span: &Range<usize>) -> Option<(usize, usize)> {
        if span.start == 0 && span.end == 0 {
            return None;
        }
        let before = self.text.get(..span.start)?;
        let line = before.matches('\n').count() + 1;
        let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        Some((line, col))
    }

    fn err(
        &self,
        field: impl Into<String>,
        span: Option<&Range<usize>>,
        message: impl Into<String>,
    ) -> SpecError {
        SpecError {
            file: self.file.to_string(),
            field: field.into(),
            line_col: span.and_then(|s| self.line_col(s)),
            message: message.into(),
        }
    }

    fn parse_error(&self, e: &toml::de::Error) -> SpecError {
        let message = e.message().trim().to_string();
        // The toml crate names the offending key in its message for unknown
        // and missing fields; keep that as the field when it does.
        let field = ["unknown field `", "missing field `"]
            .iter()
            .find_map(|p| message.split(p).nth(1).and_then(|r| r.split('`').next()))
            .unwrap_or("")
            .to_string();
        SpecError {
            file: self.file.to_string(),
            field,
            line_col: e.span().and_then(|s| self.line_col(&s)),
            message,
        }
    }

    fn matrix<T>(
        &self,
        field: &str,
        m: &Spanned<Vec<Vec<f64>>>,
        _: T,
    ) -> Result<DMatrix<f64>, SpecError> {
        let rows = m.get_ref();
        let span = m.span();
        if rows.is_empty() || rows[0].is_empty() {
            return Err(self.err(
                field,
                Some(&span),
                "expected a non-empty matrix (an array of rows)",
            ));
        }
        let ncols = rows[0].len();
        for (i, r) in rows.iter().enumerate() {
            if r.len() != ncols {
                return Err(self.err(
                    format!("{field}[{i}]"),
                    Some(&span),
                    format!("expected {ncols} entries like row 0, found {}", r.len()),
                ));
            }
            if let Some(j) = r.iter().position(|x| !x.is_finite()) {
                return Err(self.err(
                    format!("{field}[{i}][{j}]"),
                    Some(&span),
                    "expected a finite number",
                ));
            }
        }
        Ok(DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
    }

    fn weight(
        &self,
        field: &str,
        w: &Spanned<WeightSpec>,
        n: usize,
    ) -> Result<DMatrix<f64>, SpecError> {
        let span = w.span();
        let m = match w.get_ref() {
            WeightSpec::Diagonal(d) => {
                if d.len() != n {
                    return Err(self.err(
                        field,
                        Some(&span),
                        format!(
                            "expected {n} diagonal entries (one per variable of an axis), found {}",
                            d.len()
                        ),
                    ));
                }
                DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(d))
            }
            WeightSpec::Full(rows) => {
                if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                    return Err(self.err(
                        field,
                        Some(&span),
                        format!("expected a {n}x{n} matrix or {n} diagonal entries"),
                    ));
                }
                DMatrix::from_fn(n, n, |i, j| rows[i][j])
            }
        };
        if m.iter().any(|x| !x.is_finite()) {
            return Err(self.err(field, Some(&span), "expected finite numbers"));
        }
        if (&m - m.transpose()).abs().max() > 1e-12 * (1.0 + m.abs().max()) {
            return Err(self.err(field, Some(&span), "expected a symmetric matrix"));
        }
        Ok(m)
    }

    fn lower(&self, s: &SpecFile) -> Result<Problem, SpecError> {
        // name
        let name = s.name.get_ref();
        let valid = name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
            && name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !valid {
            return Err(self.err("name", Some(&s.name.span()), format!("expected an identifier of lower-case letters, digits and `_` starting with a letter, found {name:?}")));
        }
        let horizon = *s.horizon.get_ref();
        if horizon == 0 {
            return Err(self.err(
                "horizon",
                Some(&s.horizon.span()),
                "expected a horizon of at least 1 stage",
            ));
        }
        if horizon > 1000 {
            return Err(self.err(
                "horizon",
                Some(&s.horizon.span()),
                "expected a horizon of at most 1000 stages",
            ));
        }

        // model of one axis
        let m = &s.model;
        let a = self.matrix("model.a", &m.a, ())?;
        let b = self.matrix("model.b", &m.b, ())?;
        let n = a.nrows();
        if a.ncols() != n {
            return Err(self.err(
                "model.a",
                Some(&m.a.span()),
                format!("expected a square matrix, found {}x{}", n, a.ncols()),
            ));
        }
        if b.nrows() != n {
            return Err(self.err(
                "model.b",
                Some(&m.b.span()),
                format!(
                    "expected {n} rows (one per state, like `a`), found {}",
                    b.nrows()
                ),
            ));
        }
        let nu1 = b.ncols();
        let c = match &m.c {
            Some(c) => {
                let c_m = self.matrix("model.c", c, ())?;
                if c_m.ncols() != n {
                    return Err(self.err(
                        "model.c",
                        Some(&c.span()),
                        format!(
                            "expected {n} columns (one per state), found {}",
                            c_m.ncols()
                        ),
                    ));
                }
                c_m
            }
            None => DMatrix::from_fn(1, n, |_, j| if j == 0 { 1.0 } else { 0.0 }),
        };
        let (ad, bd) = match m.kind {
            ModelKind::Continuous => {
                let Some(dt) = &m.dt else {
                    return Err(self.err(
                        "model.dt",
                        None,
                        "expected a sample time `dt` in seconds for a continuous model",
                    ));
                };
                let dtv = *dt.get_ref();
                if !(dtv.is_finite() && dtv > 0.0) {
                    return Err(self.err(
                        "model.dt",
                        Some(&dt.span()),
                        format!("expected a positive, finite sample time, found {dtv}"),
                    ));
                }
                zero_order_hold(&a, &b, dtv)
            }
            ModelKind::Discrete => {
                if let Some(dt) = &m.dt {
                    return Err(self.err(
                        "model.dt",
                        Some(&dt.span()),
                        "a discrete model takes no `dt` (it is already sampled)",
                    ));
                }
                (a, b)
            }
        };
        let mut axis = DiscreteModel { a: ad, b: bd, c };
        let state_names = self.names("model.states", m.states.as_ref(), n, "x")?;
        let input_names = self.names("model.inputs", m.inputs.as_ref(), nu1, "u")?;
        let (mut axis_states, axis_inputs) = if m.input_rate {
            axis = input_rate(&axis);
            let mut st = state_names.clone();
            st.extend(input_names.iter().cloned());
            (
                st,
                input_names
                    .iter()
                    .map(|u| format!("d{u}"))
                    .collect::<Vec<_>>(),
            )
        } else {
            (state_names.clone(), input_names.clone())
        };
        let axes = *m.axes.get_ref();
        if axes == 0 || axes > 16 {
            return Err(self.err(
                "model.axes",
                Some(&m.axes.span()),
                format!("expected between 1 and 16 axes, found {axes}"),
            ));
        }
        let suffixes: Vec<String> = match &m.axis_names {
            Some(v) if v.len() == axes => v.clone(),
            Some(v) => {
                return Err(self.err(
                    "model.axis_names",
                    None,
                    format!("expected {axes} names (one per axis), found {}", v.len()),
                ));
            }
            None => ["x", "y", "z", "w"]
                .iter()
                .map(|s| s.to_string())
                .chain((4..axes).map(|i| format!("a{i}")))
                .take(axes)
                .collect(),
        };
        let model = stack_axes(&axis, axes);
        let nxa = axis.nx();
        let nua = axis.nu();
        let suffixed = |names: &[String]| -> Vec<String> {
            if axes == 1 {
                names.to_vec()
            } else {
                suffixes
                    .iter()
                    .flat_map(|sfx| names.iter().map(move |nm| format!("{nm}_{sfx}")))
                    .collect()
            }
        };
        let all_states = suffixed(&axis_states);
        let all_inputs = suffixed(&axis_inputs);
        // Also accept the applied input's name for the state it became.
        axis_states.truncate(axis_states.len());

        // cost
        let q1 = self.weight("cost.q", &s.cost.q, nxa)?;
        let r1 = self.weight("cost.r", &s.cost.r, nua)?;
        let qf1 = match &s.cost.qf {
            Some(w) => self.weight("cost.qf", w, nxa)?,
            None => q1.clone(),
        };
        let min_eig = |m: &DMatrix<f64>| m.clone().symmetric_eigen().eigenvalues.min();
        let tol = |m: &DMatrix<f64>| 1e-12 * (1.0 + m.abs().max());
        if min_eig(&q1) < -tol(&q1) {
            return Err(self.err(
                "cost.q",
                Some(&s.cost.q.span()),
                format!(
                    "expected a positive semi-definite matrix; its smallest eigenvalue is {:.3e}",
                    min_eig(&q1)
                ),
            ));
        }
        if let Some(w) = &s.cost.qf
            && min_eig(&qf1) < -tol(&qf1)
        {
            return Err(self.err(
                "cost.qf",
                Some(&w.span()),
                format!(
                    "expected a positive semi-definite matrix; its smallest eigenvalue is {:.3e}",
                    min_eig(&qf1)
                ),
            ));
        }
        if min_eig(&r1) <= tol(&r1) {
            return Err(self.err(
                "cost.r",
                Some(&s.cost.r.span()),
                format!(
                    "expected a positive definite matrix; its smallest eigenvalue is {:.3e}",
                    min_eig(&r1)
                ),
            ));
        }

        // resolve a name to (variable, stage set) per axis
        let resolve = |field: &str,
                       span: &Range<usize>,
                       name: &str|
         -> Result<Vec<(Var, StageSet, String)>, SpecError> {
            if let Some(i) = all_states.iter().position(|s| s == name) {
                return Ok(vec![(Var::State(i), StageSet::States, name.to_string())]);
            }
            if let Some(j) = all_inputs.iter().position(|s| s == name) {
                return Ok(vec![(Var::Input(j), StageSet::Inputs, name.to_string())]);
            }
            if axes > 1 {
                if let Some(i) = axis_states.iter().position(|s| s == name) {
                    return Ok((0..axes)
                        .map(|ax| {
                            (
                                Var::State(ax * nxa + i),
                                StageSet::States,
                                all_states[ax * nxa + i].clone(),
                            )
                        })
                        .collect());
                }
                if let Some(j) = axis_inputs.iter().position(|s| s == name) {
                    return Ok((0..axes)
                        .map(|ax| {
                            (
                                Var::Input(ax * nua + j),
                                StageSet::Inputs,
                                all_inputs[ax * nua + j].clone(),
                            )
                        })
                        .collect());
                }
            }
            Err(self.err(
                field,
                Some(span),
                format!(
                    "unknown variable {name:?}; expected one of {}",
                    all_states
                        .iter()
                        .chain(all_inputs.iter())
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ))
        };
        let softness = |field: &str,
                        soft: &Option<Spanned<SoftSpec>>|
         -> Result<Option<Softness>, SpecError> {
            match soft {
                None => Ok(None),
                Some(sp) => {
                    let v = sp.get_ref();
                    if !(v.rho1.is_finite() && v.rho1 >= 0.0 && v.rho2.is_finite() && v.rho2 >= 0.0)
                    {
                        return Err(self.err(
                            format!("{field}.soft"),
                            Some(&sp.span()),
                            "expected finite, non-negative penalties rho1 and rho2",
                        ));
                    }
                    if v.rho1 == 0.0 && v.rho2 == 0.0 {
                        return Err(self.err(format!("{field}.soft"), Some(&sp.span()), "expected a positive rho1 or rho2 (both zero would leave the row unconstrained)"));
                    }
                    Ok(Some(Softness {
                        rho1: v.rho1,
                        rho2: v.rho2,
                    }))
                }
            }
        };

        let mut rows = Vec::new();
        let mut bound_slots = Vec::new();
        // hard fixed bounds per variable, to check terminal equalities against
        let mut hard_bounds: Vec<(Var, f64, f64)> = Vec::new();
        for (bi, bx) in s.boxes.iter().enumerate() {
            let field = format!("boxes[{bi}]");
            let soft = softness(&field, &bx.soft)?;
            if bx.lower.is_none() && bx.upper.is_none() {
                return Err(self.err(
                    format!("{field}.upper"),
                    Some(&bx.on.span()),
                    "expected `lower`, `upper` or both",
                ));
            }
            let bound = |which: &str,
                         b: &Option<Spanned<BoundSpec>>|
             -> Result<Option<Option<f64>>, SpecError> {
                match b {
                    None => Ok(None),
                    Some(sb) => match sb.get_ref() {
                        BoundSpec::Fixed(x) if x.is_finite() => Ok(Some(Some(*x))),
                        BoundSpec::Fixed(_) => Err(self.err(
                            format!("{field}.{which}"),
                            Some(&sb.span()),
                            "expected a finite number or \"runtime\"",
                        )),
                        BoundSpec::Named(n) if n == "runtime" => Ok(Some(None)),
                        BoundSpec::Named(n) => Err(self.err(
                            format!("{field}.{which}"),
                            Some(&sb.span()),
                            format!("expected a number or \"runtime\", found {n:?}"),
                        )),
                    },
                }
            };
            let lower = bound("lower", &bx.lower)?;
            let upper = bound("upper", &bx.upper)?;
            if let (Some(Some(l)), Some(Some(u))) = (lower, upper)
                && l > u
            {
                return Err(self.err(
                    format!("{field}.lower"),
                    bx.lower.as_ref().map(|b| b.span()).as_ref(),
                    format!("lower bound {l} is above upper bound {u}"),
                ));
            }
            for name in bx.on.get_ref().to_vec() {
                for (var, stages, vname) in resolve(&format!("{field}.on"), &bx.on.span(), &name)? {
                    for (is_upper, b) in [(false, lower), (true, upper)] {
                        let Some(b) = b else { continue };
                        let sign = if is_upper { 1.0 } else { -1.0 };
                        let rhs = match b {
                            Some(x) => Value::Fixed(sign * x),
                            None => {
                                bound_slots.push(BoundSlot {
                                    label: format!(
                                        "{} bound on {vname}",
                                        if is_upper { "upper" } else { "lower" }
                                    ),
                                    var,
                                    upper: is_upper,
                                });
                                Value::Bound {
                                    slot: bound_slots.len() - 1,
                                    negate: !is_upper,
                                }
                            }
                        };
                        rows.push(RowTemplate {
                            terms: vec![(var, Value::Fixed(sign))],
                            rhs,
                            soft,
                            label: format!(
                                "{} bound on {vname}",
                                if is_upper { "upper" } else { "lower" }
                            ),
                            stages,
                        });
                    }
                    if soft.is_none() {
                        hard_bounds.push((
                            var,
                            lower.flatten().unwrap_or(f64::NEG_INFINITY),
                            upper.flatten().unwrap_or(f64::INFINITY),
                        ));
                    }
                }
            }
        }

        let mut polytopes = Vec::new();
        for (pi, p) in s.polytopes.iter().enumerate() {
            let field = format!("polytopes[{pi}]");
            let soft = softness(&field, &p.soft)?;
            let nrows = *p.rows.get_ref();
            if nrows == 0 {
                return Err(self.err(
                    format!("{field}.rows"),
                    Some(&p.rows.span()),
                    "expected at least 1 row per stage",
                ));
            }
            if p.on.get_ref().is_empty() {
                return Err(self.err(
                    format!("{field}.on"),
                    Some(&p.on.span()),
                    "expected at least one state name",
                ));
            }
            let mut states = Vec::new();
            for name in p.on.get_ref() {
                let i = all_states.iter().position(|s| s == name).ok_or_else(|| {
                    self.err(
                        format!("{field}.on"),
                        Some(&p.on.span()),
                        format!(
                            "unknown state {name:?}; expected one of {}",
                            all_states.join(", ")
                        ),
                    )
                })?;
                if states.contains(&i) {
                    return Err(self.err(
                        format!("{field}.on"),
                        Some(&p.on.span()),
                        format!("state {name:?} appears twice"),
                    ));
                }
                states.push(i);
            }
            let group = polytopes.len();
            for row in 0..nrows {
                rows.push(RowTemplate {
                    terms: states
                        .iter()
                        .enumerate()
                        .map(|(c, &i)| {
                            (
                                Var::State(i),
                                Value::Polytope {
                                    group,
                                    row,
                                    col: Some(c),
                                },
                            )
                        })
                        .collect(),
                    rhs: Value::Polytope {
                        group,
                        row,
                        col: None,
                    },
                    soft,
                    label: format!("polytope {group} row {row}"),
                    stages: StageSet::States,
                });
            }
            polytopes.push(PolytopeGroup {
                states,
                rows: nrows,
                soft,
            });
        }

        let mut terminal: Vec<TerminalRow> = Vec::new();
        for (ti, t) in s.terminal.iter().enumerate() {
            let field = format!("terminal[{ti}]");
            if !t.value.is_finite() {
                return Err(self.err(
                    format!("{field}.value"),
                    Some(&t.on.span()),
                    "expected a finite number",
                ));
            }
            for name in t.on.get_ref().to_vec() {
                for (var, _, vname) in resolve(&format!("{field}.on"), &t.on.span(), &name)? {
                    let Var::State(i) = var else {
                        return Err(self.err(
                            format!("{field}.on"),
                            Some(&t.on.span()),
                            format!("expected a state, {vname:?} is an input change"),
                        ));
                    };
                    if terminal.iter().any(|r| r.state == i) {
                        return Err(self.err(
                            format!("{field}.on"),
                            Some(&t.on.span()),
                            format!("state {vname:?} has two terminal equalities"),
                        ));
                    }
                    for &(hv, lo, hi) in &hard_bounds {
                        if hv == var && !(lo <= t.value && t.value <= hi) {
                            return Err(self.err(format!("{field}.value"), Some(&t.on.span()), format!("terminal value {} of {vname:?} contradicts its hard bounds [{lo}, {hi}]", t.value)));
                        }
                    }
                    terminal.push(TerminalRow {
                        state: i,
                        value: t.value,
                    });
                }
            }
        }
        if terminal.len() > model.nx() {
            return Err(self.err("terminal", None, "more terminal equalities than states"));
        }

        let sv = &s.solver;
        let settings = Settings {
            iterations: *sv.iterations.get_ref(),
            kappa: *sv.kappa.get_ref(),
            alpha: *sv.alpha.get_ref(),
            beta: *sv.beta.get_ref(),
            max_backtracks: *sv.max_backtracks.get_ref(),
            warm_start: sv.warm_start,
        };
        if settings.iterations == 0 || settings.iterations > 100 {
            return Err(self.err(
                "solver.iterations",
                Some(&sv.iterations.span()),
                "expected between 1 and 100 Newton iterations",
            ));
        }
        if !(settings.kappa.is_finite() && settings.kappa > 0.0) {
            return Err(self.err(
                "solver.kappa",
                Some(&sv.kappa.span()),
                "expected a positive, finite barrier weight",
            ));
        }
        if !(settings.alpha > 0.0 && settings.alpha < 0.5) {
            return Err(self.err(
                "solver.alpha",
                Some(&sv.alpha.span()),
                "expected 0 < alpha < 0.5",
            ));
        }
        if !(settings.beta > 0.0 && settings.beta < 1.0) {
            return Err(self.err(
                "solver.beta",
                Some(&sv.beta.span()),
                "expected 0 < beta < 1",
            ));
        }
        if settings.max_backtracks == 0 || settings.max_backtracks > 200 {
            return Err(self.err(
                "solver.max_backtracks",
                Some(&sv.max_backtracks.span()),
                "expected between 1 and 200 backtracking steps",
            ));
        }

        Ok(Problem {
            name: name.clone(),
            q: block_diag(&q1, axes),
            r: block_diag(&r1, axes),
            qf: block_diag(&qf1, axes),
            model,
            horizon,
            tracking: s.cost.tracking,
            rows,
            bound_slots,
            polytopes,
            terminal,
            settings,
            state_names: all_states,
            input_names: all_inputs,
            axes,
            input_rate: m.input_rate,
        })
    }

    fn names(
        &self,
        field: &str,
        names: Option<&Spanned<Vec<String>>>,
        n: usize,
        prefix: &str,
    ) -> Result<Vec<String>, SpecError> {
        match names {
            None => Ok((1..=n).map(|i| format!("{prefix}{i}")).collect()),
            Some(v) => {
                if v.get_ref().len() != n {
                    return Err(self.err(
                        field,
                        Some(&v.span()),
                        format!("expected {n} names, found {}", v.get_ref().len()),
                    ));
                }
                for (i, nm) in v.get_ref().iter().enumerate() {
                    if nm.is_empty() || v.get_ref()[..i].contains(nm) {
                        return Err(self.err(
                            field,
                            Some(&v.span()),
                            format!("expected distinct, non-empty names; {nm:?} is not"),
                        ));
                    }
                }
                Ok(v.get_ref().clone())
            }
        }
    }
}
