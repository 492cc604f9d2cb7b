//! Validation and lowering: [`SpecFile`] -> [`Problem`].
//!
//! [`parse`] deserialises the TOML (serde; `serde_path_to_error` supplies the
//! dotted path of a wrong type, an unknown or a missing key), then checks and
//! lowers one section at a time: model, cost, boxes, polytopes, terminal,
//! settings. Every check returns a [`SpecError`] naming the file, the field
//! path and, where the file has the value, its line and column, and saying
//! what was expected. Nothing here panics on any input, and sizes are capped
//! so that no input makes lowering (or a generator after it) loop or
//! allocate without bound.
//!
//! One module a section, in the order `Source::lower` reads them.

mod boxes;
mod cost;
mod model;
mod polytopes;
mod runtime;
mod solver;
mod source;
mod terminal;

pub use solver::MAX_ITERATIONS;

use std::path::Path;

use toml::Spanned;

use crate::error::{Error, SpecError};
use crate::spec::file::SpecFile;
use crate::spec::model::block_diag;
use crate::spec::names;
use crate::spec::problem::Problem;

use model::is_identifier;
use terminal::reachable_basis;

/// Longest horizon accepted.
const MAX_HORIZON: usize = 1000;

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
    let source = Source { text, file };
    let spec = source.deserialize()?;
    source.lower(&spec)
}

/// Line and column of the `name` value in valid spec text.
pub fn name_location(text: &str) -> Option<(usize, usize)> {
    let source = Source { text, file: "" };
    let spec = source.deserialize().ok()?;
    source.location(&spec.name.span())
}

/// Line and column of entry `index` of the weight `cost.<key>` (`q`, `qf` or
/// `r`) in valid spec text: the diagonal entry, or the row of a full matrix.
/// `None` when the weight is not written (`qf` defaults to `q`).
pub fn weight_location(text: &str, key: &str, index: usize) -> Option<(usize, usize)> {
    let source = Source { text, file: "" };
    let spec = source.deserialize().ok()?;
    let weight = match key {
        "q" => Some(&spec.cost.q),
        "qf" => spec.cost.qf.as_ref(),
        "r" => Some(&spec.cost.r),
        _ => None,
    }?;
    source.location(&weight.get_ref().get(index)?.span())
}

/// The spec's text and name: turns spans into line:column for errors.
struct Source<'a> {
    text: &'a str,
    file: &'a str,
}

impl Source<'_> {
    fn lower(&self, s: &SpecFile) -> Result<Problem, SpecError> {
        let name = self.spec_name(&s.name)?;
        let horizon = self.horizon(&s.horizon)?;
        let model = self.model(&s.model)?;
        let cost = self.cost(&s.cost, &model)?;
        let boxes = self.boxes(&s.boxes, &model.vars)?;
        let (polytope_rows, polytopes) = self.polytopes(&s.polytopes, &model.vars)?;
        let reachable = reachable_basis(&model.stacked.a, &model.stacked.b, horizon);
        let terminal = self.terminal(&s.terminal, &model.vars, &boxes.hard, &reachable, horizon)?;
        let settings = self.settings(&s.solver)?;
        let runtime = self.runtime(s, &model)?;

        let axes = model.vars.axes;
        let mut rows = boxes.rows;
        rows.extend(polytope_rows);
        let problem = Problem {
            name,
            model: model.stacked,
            horizon,
            q: block_diag(&cost.q, axes),
            r: block_diag(&cost.r, axes),
            qf: block_diag(&cost.qf, axes),
            tracking: s.cost.tracking,
            rows,
            bound_slots: boxes.bound_slots,
            polytopes,
            terminal,
            settings,
            state_names: model.vars.states,
            input_names: model.vars.inputs,
            axes,
            input_rate: s.model.input_rate,
            runtime,
        };
        self.distinct_bound_names(&problem)?;
        Ok(problem)
    }

    /// Each run-time bound is a parameter named `<side>_<variable>`, the
    /// second on one side of one variable `<side>_<variable>_2`, ...; a
    /// variable whose own name ends so (`p_2` beside two bounds on `p`)
    /// would give two parameters one name.
    fn distinct_bound_names(&self, problem: &Problem) -> Result<(), SpecError> {
        let mut seen: Vec<(String, &str)> = Vec::new();
        for (slot, bound) in problem.bound_slots.iter().enumerate() {
            let name = problem.bound_param_name(slot);
            if let Some((_, first)) = seen.iter().find(|(n, _)| *n == name) {
                return Err(self.error(
                    "boxes",
                    format!(
                        "the run-time {} and the run-time {first} would both be the parameter `{name}`; expected another name for one of the variables (a second run-time bound on one side of a variable is named with `_2`)",
                        bound.label
                    ),
                ));
            }
            seen.push((name, &bound.label));
        }
        Ok(())
    }

    fn spec_name(&self, name: &Spanned<String>) -> Result<String, SpecError> {
        let value = name.get_ref();
        if !is_identifier(value) {
            return Err(self.error_at(
                "name",
                name.span(),
                format!(
                    "expected an identifier of lower-case letters, digits and `_`, \
                     starting with a letter and not a Rust or C keyword, found {value:?}"
                ),
            ));
        }
        if let Some(why) = names::reserved(value) {
            return Err(self.error_at(
                "name",
                name.span(),
                format!(
                    "{value:?} is {why}; expected another name (it names the Rust module \
                     and prefixes every C symbol and file)"
                ),
            ));
        }
        Ok(value.clone())
    }

    fn horizon(&self, horizon: &Spanned<usize>) -> Result<usize, SpecError> {
        let t = *horizon.get_ref();
        if !(1..=MAX_HORIZON).contains(&t) {
            return Err(self.error_at(
                "horizon",
                horizon.span(),
                format!("expected a horizon of 1 to {MAX_HORIZON} stages, found {t}"),
            ));
        }
        Ok(t)
    }
}
