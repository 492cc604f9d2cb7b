//! The run-time parameters of one solve as a JSON file (the CLI's `--params`).
//!
//! Every field is optional; what is left out takes the default below.
//!
//! ```json
//! {
//!   "x0": [0.0, 0.0, 0.0, 0.0],
//!   "w": [0.0, 0.0, 0.0, 0.0],
//!   "setpoint": [1.0],
//!   "bounds": { "lower_p": -0.25, "upper_p": 0.25 },
//!   "polytopes": [
//!     { "a": [[1, 0], [0, 1], [-1, 0], [0, -1]], "b": [0.25, 0.25, 0.25, 0.25] },
//!     { "stages": [ { "a": [[1, 0]], "b": [0.5] }, "... one per stage k = 1..=T" ] }
//!   ]
//! }
//! ```
//!
//! - `x0` (nx numbers): the current state estimate x(0).
//! - `w` (nx numbers): the disturbance estimate. For an input-rate model its
//!   input components should be zero (see [`crate::instance::target`]).
//! - `setpoint` (ny numbers) or `target` (nx numbers), not both, and only for
//!   a problem with a tracking cost: the target state xS is
//!   [`crate::instance::target::target_state`]`(setpoint, w)`, or `target` itself.
//! - `bounds`: the run-time box bounds by name, `lower_<variable>` and
//!   `upper_<variable>` (e.g. `lower_p`, `upper_p_x`); see [`bound_name`].
//! - `polytopes`: one entry per polytope group of the spec, in spec order.
//!   Either `{ "a", "b" }` for every stage, or `{ "stages": [...] }` with one
//!   `{ "a", "b" }` per stage k = 1..=T. `a` has one row per polytope row and
//!   one column per state of the group; the rows read `a_i' x <= b_i`.
//!
//! # Defaults (a non-trivial instance for every shipped model)
//!
//! - `x0`: zero for a tracking problem; for a regulation problem (no tracking
//!   cost) every output state one unit away from the origin,
//!   `x0 = C' (1, ..., 1)` ([`DEFAULT_OFFSET`]);
//! - `w`: zero;
//! - `setpoint` (tracking problems): one unit along every output, so the
//!   vehicle starts [`DEFAULT_OFFSET`] away from its setpoint in each axis;
//! - `bounds`: `lower_* = -0.25`, `upper_* = +0.25` ([`DEFAULT_BAND`]): a band
//!   around the start that the setpoint lies outside of, so the run-time rows
//!   are active;
//! - `polytopes`: per group and stage the regular polygon of `rows` faces at
//!   distance [`DEFAULT_BAND`] from the origin (normals `(cos 2 pi i / rows,
//!   sin 2 pi i / rows)` on the group's first two states; one state:
//!   alternating `+-1`; three or more: `+-e_j` in turn), also active.
//!
//! For the shipped models this gives: `ardrone_axis` heads from rest at 0 for
//! p = 1 m past its soft operating band |p| <= 0.25 and its soft speed limit;
//! `ardrone_planar` the same towards (1, 1) out of the square |p_x|, |p_y|
//! <= 0.25; `masses` pulls mass 1 back from 1 m against |u| <= 0.5.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;

use crate::error::{Error, ParamsError};
use crate::instance::params::{Params, PolytopeStage};
use crate::spec::problem::Problem;

mod check;
mod from_file;
mod runtime;
#[cfg(test)]
mod tests;

pub use check::check_params;
use from_file::fill_stages;
pub use from_file::params_from_file;

/// How far the default start is from the setpoint (or, regulating, from the origin).
pub const DEFAULT_OFFSET: f64 = 1.0;
/// Half-width of the default run-time bounds and polytopes.
pub const DEFAULT_BAND: f64 = 0.25;

/// The file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamsFile {
    pub x0: Option<Vec<f64>>,
    pub w: Option<Vec<f64>>,
    pub setpoint: Option<Vec<f64>>,
    pub target: Option<VectorOrStages>,
    #[serde(default)]
    pub bounds: BTreeMap<String, f64>,
    pub polytopes: Option<Vec<PolytopeEntry>>,
    /// The run-time axis `A` (`[model] runtime = ["a"]`): a matrix, or
    /// `{"stages": [...]}` with T of them when the model is time-varying.
    pub a: Option<MatrixOrStages>,
    pub b: Option<MatrixOrStages>,
    /// 0/1 matrices: accepted when every 1 is inside the spec's pattern
    /// (the pattern is the generated solver's; it cannot grow at run time).
    pub pattern_a: Option<Vec<Vec<f64>>>,
    pub pattern_b: Option<Vec<Vec<f64>>>,
    /// Run-time diagonal weights of one axis (`[cost] runtime`).
    pub q: Option<Vec<f64>>,
    pub r: Option<Vec<f64>>,
    pub qf: Option<Vec<f64>>,
}

/// A matrix (rows), or one per stage.
#[derive(Debug, Clone, Deserialize)]
#[serde(
    untagged,
    expecting = "a matrix (an array of rows) or {\"stages\": [matrix, ...]}"
)]
pub enum MatrixOrStages {
    Matrix(Vec<Vec<f64>>),
    Stages { stages: Vec<Vec<Vec<f64>>> },
}

/// A vector, or one per stage.
#[derive(Debug, Clone, Deserialize)]
#[serde(
    untagged,
    expecting = "an array of numbers or {\"stages\": [array, ...]}"
)]
pub enum VectorOrStages {
    Vector(Vec<f64>),
    Stages { stages: Vec<Vec<f64>> },
}

/// One polytope group: the same rows at every stage, or rows per stage.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolytopeEntry {
    pub a: Option<Vec<Vec<f64>>>,
    pub b: Option<Vec<f64>>,
    pub stages: Option<Vec<StageRows>>,
}

/// One stage's rows `a_i' x <= b_i`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRows {
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
}

/// The name of a run-time bound slot: `lower_<variable>` or
/// `upper_<variable>` ([`Problem::bound_param_name`], the generated
/// `Params` field of the slot).
pub fn bound_name(problem: &Problem, slot: usize) -> String {
    problem.bound_param_name(slot)
}

/// The documented defaults (module docs).
pub fn default_params(problem: &Problem) -> Params {
    let mut params = Params::zeros(problem);
    if problem.tracking {
        let setpoint = DVector::from_element(problem.ny(), DEFAULT_OFFSET);
        params.target = crate::instance::target::target_state(problem, &setpoint, &params.w);
        fill_stages(problem, &mut params);
    } else {
        params.x0 =
            problem.model.c.transpose() * DVector::from_element(problem.ny(), DEFAULT_OFFSET);
    }
    for (slot, s) in problem.bound_slots.iter().enumerate() {
        params.bounds[slot] = if s.upper { DEFAULT_BAND } else { -DEFAULT_BAND };
    }
    for (g, group) in problem.polytopes.iter().enumerate() {
        let stage = default_polytope(group.rows, group.states.len());
        params.polytopes[g] = vec![stage; problem.horizon];
    }
    params
}

/// The regular polygon (or its 1-D / n-D stand-in) of the module docs.
fn default_polytope(rows: usize, dims: usize) -> PolytopeStage {
    let a = DMatrix::from_fn(rows, dims, |i, j| match dims {
        1 => {
            if i % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        }
        2 => {
            let angle = 2.0 * PI * i as f64 / rows as f64;
            if j == 0 { angle.cos() } else { angle.sin() }
        }
        _ => {
            let (axis, sign) = ((i / 2) % dims, if i % 2 == 0 { 1.0 } else { -1.0 });
            if j == axis { sign } else { 0.0 }
        }
    });
    PolytopeStage {
        a,
        b: DVector::from_element(rows, DEFAULT_BAND),
    }
}

/// Read a params file; errors name the file and the field.
pub fn load_params(problem: &Problem, path: impl AsRef<Path>) -> Result<Params, Error> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    Ok(parse_params(problem, &text, &path.display().to_string())?)
}

/// Parse params file text; `file` names it in errors.
pub fn parse_params(problem: &Problem, text: &str, file: &str) -> Result<Params, ParamsError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let parsed: ParamsFile = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.inner();
        let message = inner.to_string();
        // serde_json appends the position; it goes into `line_col` instead.
        let suffix = format!(" at line {} column {}", inner.line(), inner.column());
        let message = message.strip_suffix(&suffix).unwrap_or(&message);
        let field = if path.is_empty() || path == "." || path == "?" {
            String::new()
        } else {
            path
        };
        ParamsError {
            file: file.to_string(),
            field,
            line_col: Some((inner.line(), inner.column())),
            message: message.to_string(),
        }
    })?;
    params_from_file(problem, &parsed).map_err(|e| e.in_file(file))
}

/// A field of the parameters and what is wrong with it; the caller adds the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted field path, as in the params file.
    pub field: String,
    pub message: String,
}

impl FieldError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> FieldError {
        FieldError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The error, located in `file` (no line and column: the file parsed).
    pub fn in_file(self, file: &str) -> ParamsError {
        ParamsError {
            file: file.to_string(),
            field: self.field,
            line_col: None,
            message: self.message,
        }
    }
}

/// `1 number`, `4 numbers`; `1 entry`, `2 entries`.
fn count(n: usize, noun: &str) -> String {
    match (n, noun.strip_suffix('y')) {
        (1, _) => format!("1 {noun}"),
        (_, Some(stem)) => format!("{n} {stem}ies"),
        (_, None) => format!("{n} {noun}s"),
    }
}
