//! The problem spec as written in TOML: one file describes one solver.
//!
//! These types mirror the file one to one (serde, `deny_unknown_fields`);
//! [`crate::lower`] validates them and turns them into a [`crate::Problem`].
//! Fields that validation wants to point at by line and column are wrapped in
//! [`toml::Spanned`].

use serde::Deserialize;
use toml::Spanned;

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
    pub kind: ModelKind,
    /// Sample time in seconds (required for `continuous`).
    pub dt: Option<Spanned<f64>>,
    pub a: Spanned<Vec<Vec<f64>>>,
    pub b: Spanned<Vec<Vec<f64>>>,
    /// Output (position) rows; defaults to the first state.
    pub c: Option<Spanned<Vec<Vec<f64>>>>,
    /// Augment the state with the last applied input; the decision is its change (paper eq. 6).
    #[serde(default)]
    pub input_rate: bool,
    /// Stack this many identical decoupled axes block-diagonally.
    #[serde(default = "one")]
    pub axes: Spanned<usize>,
    /// Suffixes of the stacked axes' names (default x, y, z, ...).
    pub axis_names: Option<Vec<String>>,
    /// Names of the states (default x1, x2, ...).
    pub states: Option<Spanned<Vec<String>>>,
    /// Names of the inputs (default u1, u2, ...).
    pub inputs: Option<Spanned<Vec<String>>>,
}

fn one() -> Spanned<usize> {
    Spanned::new(0..0, 1)
}

/// A weight: a diagonal as a vector, or a full matrix.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum WeightSpec {
    Diagonal(Vec<f64>),
    Full(Vec<Vec<f64>>),
}

/// Quadratic cost of one axis (replicated over the stacked axes).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSpec {
    pub q: Spanned<WeightSpec>,
    pub r: Spanned<WeightSpec>,
    /// Terminal weight; defaults to `q`.
    pub qf: Option<Spanned<WeightSpec>>,
    /// Track a target state that arrives at run time (linear term of eq. 11).
    #[serde(default = "yes")]
    pub tracking: bool,
}

fn yes() -> bool {
    true
}

/// A bound in a box: a number fixed in the spec, or the word `"runtime"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum BoundSpec {
    Fixed(f64),
    Named(String),
}

/// Penalties of a soft row: `rho1 * s + rho2 * s^2` (ALGORITHM.md section 3).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SoftSpec {
    pub rho1: f64,
    pub rho2: f64,
}

/// The variable(s) a box applies to: one name or a list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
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
    pub on: Spanned<Vec<String>>,
    pub rows: Spanned<usize>,
    pub soft: Option<Spanned<SoftSpec>>,
}

/// `x_i(T) = value`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminalSpec {
    pub on: Spanned<Names>,
    #[serde(default)]
    pub value: f64,
}

/// Solver settings (ALGORITHM.md section 2).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    pub iterations: Spanned<usize>,
    pub kappa: Spanned<f64>,
    pub alpha: Spanned<f64>,
    pub beta: Spanned<f64>,
    pub max_backtracks: Spanned<usize>,
    pub warm_start: bool,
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
        }
    }
}
