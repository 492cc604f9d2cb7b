//! The problem spec as written in TOML: one file describes one solver.
//!
//! These types mirror the file one to one (serde, `deny_unknown_fields`);
//! [`crate::spec::lower`] validates them and turns them into a [`crate::Problem`].
//! Values that validation may need to point at are wrapped in
//! [`toml::Spanned`], down to single matrix entries, so an error can give
//! the exact line and column.

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use toml::Spanned;

/// A matrix as an array of rows, every entry with its place in the file.
pub type MatrixSpec = Spanned<Vec<Spanned<Vec<Spanned<f64>>>>>;

/// A whole spec file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// Used for emitted symbols: must be a lower-case identifier.
    pub name: Spanned<String>,
    /// Prediction horizon T (number of stages).
    pub horizon: Spanned<usize>,
    pub model: ModelSpec,
    pub cost: CostSpec,
    /// Box constraints, `[[boxes]]`.
    #[serde(default)]
    pub boxes: Vec<BoxSpec>,
    /// Polytope rows whose coefficients arrive at run time, `[[polytopes]]`.
    #[serde(default)]
    pub polytopes: Vec<PolytopeSpec>,
    /// Terminal equalities on x(T), `[[terminal]]`.
    #[serde(default)]
    pub terminal: Vec<TerminalSpec>,
    #[serde(default)]
    pub solver: SolverSpec,
}

/// How the model is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// `a`, `b` continuous; discretised by zero-order hold over `dt`.
    Continuous,
    /// `a`, `b` already discrete.
    Discrete,
}

/// The vehicle model of one axis.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub kind: Spanned<ModelKind>,
    /// Sample time in seconds (required for `continuous`, refused for `discrete`).
    pub dt: Option<Spanned<f64>>,
    pub a: MatrixSpec,
    pub b: MatrixSpec,
    /// Output (position) rows; defaults to the first state.
    pub c: Option<MatrixSpec>,
    /// Augment the state with the last applied input; the decision is its change (paper eq. 6).
    #[serde(default)]
    pub input_rate: bool,
    /// Stack this many identical decoupled axes block-diagonally.
    #[serde(default = "one")]
    pub axes: Spanned<usize>,
    /// Suffixes of the stacked axes' names (default x, y, z, w, a4, a5, ...).
    pub axis_names: Option<Spanned<Vec<String>>>,
    /// Names of the states (default x1, x2, ...).
    pub states: Option<Spanned<Vec<String>>>,
    /// Names of the inputs (default u1, u2, ...).
    pub inputs: Option<Spanned<Vec<String>>>,
    /// Matrices that arrive at run time: `"a"`, `"b"` (the written `a`, `b`
    /// are the nominal values, and their non-zeros the pattern).
    #[serde(default)]
    pub runtime: Option<Spanned<Vec<Spanned<String>>>>,
    /// The run-time matrices are one per stage, A(k), B(k) for k = 0..T-1.
    #[serde(default)]
    pub time_varying: Option<Spanned<bool>>,
    /// 0/1 matrices: entries of a run-time `a` (`b`) that are zero in the
    /// nominal model but may be non-zero at run time.
    pub pattern_a: Option<MatrixSpec>,
    pub pattern_b: Option<MatrixSpec>,
}

/// Defaults carry the empty span at 0: "not written in the file".
fn one() -> Spanned<usize> {
    Spanned::new(0..0, 1)
}

/// A weight: a diagonal as a vector (`[1.0, 0.2]`) or a full matrix
/// (`[[1.0, 0.1], [0.1, 2.0]]`); which one is decided by the entries.
pub type WeightSpec = Spanned<Vec<Spanned<WeightEntry>>>;

/// One entry of a weight's outer array.
#[derive(Debug, Clone, PartialEq)]
pub enum WeightEntry {
    /// A diagonal entry.
    Number(f64),
    /// A row of a full matrix.
    Row(Vec<Spanned<f64>>),
}

// Hand-written rather than `untagged` so that the entries of a row keep their
// spans (an untagged enum buffers the value and loses them) and a wrong type
// says what a weight entry may be.
impl<'de> Deserialize<'de> for WeightEntry {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct EntryVisitor;

        impl<'de> Visitor<'de> for EntryVisitor {
            type Value = WeightEntry;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (a diagonal entry) or an array of numbers (a row)")
            }

            fn visit_f64<E: de::Error>(self, v: f64) -> Result<WeightEntry, E> {
                Ok(WeightEntry::Number(v))
            }

            fn visit_i64<E: de::Error>(self, v: i64) -> Result<WeightEntry, E> {
                Ok(WeightEntry::Number(v as f64))
            }

            fn visit_u64<E: de::Error>(self, v: u64) -> Result<WeightEntry, E> {
                Ok(WeightEntry::Number(v as f64))
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<WeightEntry, A::Error> {
                let mut row = Vec::new();
                while let Some(x) = seq.next_element()? {
                    row.push(x);
                }
                Ok(WeightEntry::Row(row))
            }
        }

        deserializer.deserialize_any(EntryVisitor)
    }
}

/// Quadratic cost of one axis (replicated over the stacked axes).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSpec {
    pub q: WeightSpec,
    pub r: WeightSpec,
    /// Terminal weight; defaults to `q`.
    pub qf: Option<WeightSpec>,
    /// Track a target state that arrives at run time (linear term of eq. 11).
    #[serde(default = "yes")]
    pub tracking: bool,
    /// Diagonal weights that arrive at run time: `"q"`, `"r"`, `"qf"`.
    #[serde(default)]
    pub runtime: Option<Spanned<Vec<Spanned<String>>>>,
    /// `"per_stage"`: one target state per stage k = 1..=T; `"per_solve"`
    /// (the default): one for the whole horizon.
    pub reference: Option<Spanned<String>>,
}

fn yes() -> bool {
    true
}

/// A bound in a box: a number fixed in the spec, or the word `"runtime"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged, expecting = "a number or the string \"runtime\"")]
pub enum BoundSpec {
    Fixed(f64),
    Named(String),
}

/// Penalties of a soft row: `rho1 * s + rho2 * s^2` (docs/method.md section 3).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SoftSpec {
    pub rho1: Spanned<f64>,
    pub rho2: Spanned<f64>,
}

/// The variable(s) a box applies to: one name or a list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged, expecting = "a variable name or an array of names")]
pub enum Names {
    One(String),
    Many(Vec<String>),
}

impl Names {
    pub fn to_vec(&self) -> Vec<String> {
        match self {
            Names::One(n) => vec![n.clone()],
            Names::Many(v) => v.clone(),
        }
    }
}

/// `lower <= v <= upper` on a state, an input or (in input-rate form) an input change.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub on: Spanned<Names>,
    pub lower: Option<Spanned<BoundSpec>>,
    pub upper: Option<Spanned<BoundSpec>>,
    /// Absent: hard.
    pub soft: Option<Spanned<SoftSpec>>,
}

/// `rows` rows `a_i' (states) <= b_i` per stage, a_i and b_i given at run time per stage.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolytopeSpec {
    pub on: Spanned<Names>,
    pub rows: Spanned<usize>,
    pub soft: Option<Spanned<SoftSpec>>,
}

/// `x_i(T) = value`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminalSpec {
    pub on: Spanned<Names>,
    #[serde(default = "zero")]
    pub value: Spanned<f64>,
}

fn zero() -> Spanned<f64> {
    Spanned::new(0..0, 0.0)
}

/// Solver settings (docs/method.md section 2).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    pub iterations: Spanned<usize>,
    pub kappa: Spanned<f64>,
    pub alpha: Spanned<f64>,
    pub beta: Spanned<f64>,
    pub max_backtracks: Spanned<usize>,
    pub warm_start: bool,
    pub factorization: Spanned<crate::spec::problem::Factorization>,
    pub primal_tolerance: Spanned<f64>,
    pub precision: Spanned<crate::spec::problem::Precision>,
    pub fma: bool,
}

impl Default for SolverSpec {
    fn default() -> Self {
        let d = crate::Settings::default();
        SolverSpec {
            iterations: Spanned::new(0..0, d.iterations),
            kappa: Spanned::new(0..0, d.kappa),
            alpha: Spanned::new(0..0, d.alpha),
            beta: Spanned::new(0..0, d.beta),
            max_backtracks: Spanned::new(0..0, d.max_backtracks),
            warm_start: d.warm_start,
            factorization: Spanned::new(0..0, d.factorization),
            primal_tolerance: Spanned::new(0..0, d.primal_tolerance),
            precision: Spanned::new(0..0, d.precision),
            fma: d.fma,
        }
    }
}
