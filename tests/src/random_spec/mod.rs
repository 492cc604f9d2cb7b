//! Seeded random specs: problems nobody here picked (issue 12 item 4),
//! written as spec TOML so that the whole pipeline runs on them (parse,
//! validation, description, reference, export), with random run-time
//! parameters for each ([`comparable_instance`]).
//!
//! What a spec covers: 1-3 axes, 1-8 plant states and 1-4 inputs per axis,
//! continuous and discrete models, input-rate form on and off, default and
//! random output rows, diagonal weights with zeros on some states and full
//! (non-diagonal, possibly rank-deficient) Q, Qf and R, tracking on and off,
//! hard, soft, one-sided and run-time boxes (on one name, on lists, on every
//! axis or one), polytope groups (hard and soft), terminal rows, T = 1-60 and
//! random solver settings (some keys left at their defaults).
//!
//! Every spec is **well-posed by construction**: its KKT matrix is
//! non-singular and its hard rows have an interior.
//! - R is positive definite (a positive diagonal, or `L L' + D` with
//!   `D > 0`); Q and Qf are positive semi-definite. With R > 0 the cost is
//!   positive definite on the null space of the dynamics (the states follow
//!   from the inputs), so the KKT matrix is non-singular exactly when the
//!   equality rows are independent:
//! - terminal rows are on distinct states whose rows of the reachability
//!   matrix `[A^(T-1) B ... A B B]` are linearly independent (each new row
//!   keeps at least 1e-3 of the largest row's norm after projecting out the
//!   ones before; checked on the discrete, augmented model of one axis, the
//!   axes being identical and decoupled);
//! - hard boxes have `lower < upper` and overlap, terminal values lie
//!   strictly inside every hard box on their state, and a variable has at
//!   most one run-time hard box and then no fixed one, so the band of width
//!   at least 0.2 that [`crate::random_params`] gives it is its interior
//!   (in the [`Family::Comparable`] family both may meet, and both contain 0);
//! - the model's growth over the horizon is bounded (`||A^T||_1 <= 1e3`,
//!   damped until it is), so the numbers stay moderate.
//!
//! [`Family::Comparable`] specs have, besides, feasible instances where
//! optimality is compared with Clarabel: hard rows only on the inputs (the
//! decision and, in input-rate form, the remembered input), every one with 0
//! strictly inside; soft rows on the plant states and in every polytope;
//! terminal values 0. [`comparable_instance`] then scales x0 and w towards
//! 0 until the least-norm inputs that meet the terminal rows satisfy every
//! hard row with a margin (at x0 = w = 0, du = 0 does), so the instance has
//! a strictly feasible point.
//!
//! Edge cases ([`Edge`]) are forced on about a quarter of the specs: T = 1,
//! a single state, as many terminal rows as the reachability rank allows, and
//! a state with no weight and no row.

use fastmpc_codegen::{Params, Problem, StructuredQp};
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use toml::Value;

use crate::{random_params, seeded};

mod draw;
mod model;
mod rows;
mod text;

use model::*;
use text::*;

/// Which specs a seed makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Any well-posed spec: hard rows anywhere (instances start inside
    /// them, but need not be feasible).
    Any,
    /// Well-posed specs whose instances ([`comparable_instance`]) are
    /// feasible: hard rows only on inputs, soft rows on states.
    Comparable,
}

/// An edge case forced on a spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edge {
    /// T = 1.
    HorizonOne,
    /// One axis, one plant state, no input-rate form: nx = 1.
    OneState,
    /// A terminal row on every state the reachability rank allows.
    ManyTerminalRows,
    /// A plant state with zero weight in Q and Qf and no box, polytope or
    /// terminal row on it (on every axis).
    UnweightedFreeState,
}

/// One random spec.
#[derive(Debug, Clone)]
pub struct RandomSpec {
    pub seed: u64,
    pub family: Family,
    pub edge: Option<Edge>,
    /// The spec file.
    pub text: String,
    /// One line: sizes and features, for reports.
    pub summary: String,
}

impl RandomSpec {
    /// The file name errors are reported against.
    pub fn file_name(&self) -> String {
        format!("random_{}.toml", self.seed)
    }

    /// Parse and validate the spec.
    pub fn parse(&self) -> Result<Problem, fastmpc_codegen::SpecError> {
        fastmpc_codegen::spec::parse(&self.text, &self.file_name())
    }
}

/// Options every spec of a run shares.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SpecOptions {
    /// Written as `[solver] factorization = "..."` when set (issue 12
    /// item 1: run the same specs through either factorisation).
    pub factorization: Option<String>,
    /// Issue 20: every spec is discrete and takes something of its model,
    /// weights or reference at run time (a private `RuntimePlan`).
    pub runtime: bool,
}

/// The spec of `seed` in `family` (the same text on every machine).
pub fn random_spec(seed: u64, family: Family) -> RandomSpec {
    random_spec_with(seed, family, &SpecOptions::default())
}

/// [`random_spec`] with run-wide options.
pub fn random_spec_with(seed: u64, family: Family, options: &SpecOptions) -> RandomSpec {
    // Distinct streams for the two families of one seed.
    let stream = match family {
        Family::Any => 0x5eed_0000_0000_0000,
        Family::Comparable => 0xc0de_0000_0000_0000,
    } ^ if options.runtime {
        0x0000_2020_0000_0000
    } else {
        0
    };
    let mut rng = seeded(seed ^ stream);
    let plan = Plan::draw(&mut rng, seed, family, options);
    RandomSpec {
        seed,
        family,
        edge: plan.edge,
        summary: plan.summary(),
        text: plan.toml(),
    }
}

/// Random run-time parameters with a strictly feasible point, for a spec
/// of the [`Family::Comparable`] family: [`crate::random_params`], then x0
/// and w scaled towards 0 (halving) until the least-norm inputs that meet
/// the terminal rows are moderate and keep every hard row at least 1e-3
/// inside ([`strictly_feasible_point`]). Returns the
/// parameters and the scale; None when even x0 = w = 0 has no such point
/// (not a comparable spec).
pub fn comparable_instance(problem: &Problem, rng: &mut impl Rng) -> Option<(Params, f64)> {
    let mut params = random_params(problem, rng);
    let (x0, w) = (params.x0.clone(), params.w.clone());
    let mut scale = 1.0;
    for _ in 0..40 {
        params.x0 = &x0 * scale;
        params.w = &w * scale;
        if strictly_feasible_point(problem, &params).is_some() {
            return Some((params, scale));
        }
        scale *= 0.5;
    }
    params.x0.fill(0.0);
    params.w.fill(0.0);
    strictly_feasible_point(problem, &params).map(|_| (params, 0.0))
}

/// Largest entry of the feasible point [`strictly_feasible_point`] accepts.
const MODERATE: f64 = 10.0;

/// The least-norm inputs that meet the terminal rows from x0 under w, and
/// the states they give, as z; Some when its entries are at most 10 and
/// every hard row holds with a margin of 1e-3 (1 + |rhs|) there.
pub fn strictly_feasible_point(problem: &Problem, params: &Params) -> Option<DVector<f64>> {
    let (nx, nu, t) = (problem.nx(), problem.nu(), problem.horizon);
    // The solve's A(k), B(k) (run-time ones where the spec has them).
    let qp0 = StructuredQp::new(problem, params);
    let (a, b) = (&qp0.a, &qp0.b);
    // Free response and the map from the inputs to x(T):
    // x(T) = Phi(T, 0) x0 + sum_k Phi(T, k+1) (B(k) du(k) + w).
    let mut free = params.x0.clone();
    for ak in a {
        free = ak * &free + &params.w;
    }
    let mut reach = DMatrix::zeros(nx, t * nu);
    let mut power = DMatrix::identity(nx, nx);
    for k in (0..t).rev() {
        reach
            .view_mut((0, k * nu), (nx, nu))
            .copy_from(&(&power * &b[k]));
        power = &power * &a[k];
    }
    let inputs = if problem.terminal.is_empty() {
        DVector::zeros(t * nu)
    } else {
        let ef = problem.ef();
        let m = &ef * &reach;
        let rhs = problem.ef_rhs() - &ef * &free;
        let svd = m.svd(true, true);
        let tolerance = 1e-12 * svd.singular_values.max();
        svd.solve(&rhs, tolerance).ok()?
    };
    let mut z = DVector::zeros(problem.nz());
    let mut x = params.x0.clone();
    for k in 0..t {
        let du = inputs.rows(k * nu, nu);
        x = &a[k] * &x + &b[k] * du + &params.w;
        let du_at = problem.stage_offset(k) + if k >= 1 { nx } else { 0 };
        z.rows_mut(du_at, nu).copy_from(&du);
        z.rows_mut(problem.stage_offset(k + 1), nx).copy_from(&x);
    }
    // A moderate point: an instance that needs huge inputs (a terminal row
    // reached in one short step) has an optimum of 1e7 and is no test.
    if z.amax() > MODERATE {
        return None;
    }
    let qp = StructuredQp::new(problem, params);
    for (k, stage) in qp.stages.iter().enumerate() {
        let zk = z.rows(problem.stage_offset(k), stage.h.nrows());
        for row in stage.rows.iter().filter(|r| r.soft.is_none()) {
            if row.rhs - row.a.dot(&zk) < 1e-3 * (1.0 + row.rhs.abs()) {
                return None;
            }
        }
    }
    Some(z)
}

// ---- the plan of a spec ---------------------------------------------------

/// A weight as written: a diagonal or a full matrix.
#[derive(Debug, Clone)]
enum Weight {
    Diagonal(Vec<f64>),
    Full(DMatrix<f64>),
}

impl Weight {
    fn diagonal(&self, i: usize) -> f64 {
        match self {
            Weight::Diagonal(d) => d[i],
            Weight::Full(m) => m[(i, i)],
        }
    }

    fn toml(&self) -> Value {
        match self {
            Weight::Diagonal(d) => numbers(d),
            Weight::Full(m) => matrix(m),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Bound {
    Fixed(f64),
    Runtime,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Soft {
    rho1: f64,
    rho2: f64,
}

#[derive(Debug, Clone)]
struct BoxPlan {
    on: Vec<String>,
    lower: Option<Bound>,
    upper: Option<Bound>,
    soft: Option<Soft>,
}

#[derive(Debug, Clone)]
struct PolytopePlan {
    on: Vec<String>,
    rows: usize,
    soft: Option<Soft>,
}

#[derive(Debug, Clone)]
struct TerminalPlan {
    on: Vec<String>,
    /// None: the key is left out (value 0).
    value: Option<f64>,
}

/// Solver settings; None keys are left at their defaults.
#[derive(Debug, Clone, Default)]
struct SolverPlan {
    iterations: Option<usize>,
    kappa: Option<f64>,
    alpha: Option<f64>,
    beta: Option<f64>,
    max_backtracks: Option<usize>,
    warm_start: Option<bool>,
    factorization: Option<String>,
}

/// What kind of variable an axis-level variable is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// A state of the plant model.
    Plant,
    /// The remembered input of the input-rate form (a state).
    Remembered,
    /// The decision: the input, or its change in input-rate form.
    Decision,
}

/// What the boxes put on one variable of one axis.
#[derive(Debug, Clone, Copy, Default)]
struct Bounded {
    /// Intersection of the fixed hard boxes.
    hard_lower: Option<f64>,
    hard_upper: Option<f64>,
    /// A run-time hard box.
    runtime_hard: bool,
    /// Any row at all (hard, soft, polytope).
    any_row: bool,
}

/// Everything a spec says, before it is written out.
#[derive(Debug, Clone)]
struct Plan {
    family: Family,
    edge: Option<Edge>,
    name: String,
    horizon: usize,
    /// Continuous with this `dt`, or discrete.
    dt: Option<f64>,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: Option<DMatrix<f64>>,
    input_rate: bool,
    axes: usize,
    /// Whether `axes` is written (it must be when above 1).
    write_axes: bool,
    axis_names: Option<Vec<String>>,
    /// Written names (None: the defaults x1.., u1..).
    write_names: bool,
    states: Vec<String>,
    inputs: Vec<String>,
    q: Weight,
    qf: Option<Weight>,
    r: Weight,
    tracking: Option<bool>,
    boxes: Vec<BoxPlan>,
    polytopes: Vec<PolytopePlan>,
    terminal: Vec<TerminalPlan>,
    solver: Option<SolverPlan>,
    /// The unweighted, unconstrained plant state of [`Edge::UnweightedFreeState`].
    free_state: Option<usize>,
    /// What arrives at run time (issue 20).
    runtime: Option<RuntimePlan>,
}

/// Issue 20: what of the model and the cost a spec takes at run time.
#[derive(Debug, Clone, Default)]
struct RuntimePlan {
    a: bool,
    b: bool,
    time_varying: bool,
    /// 0/1 patterns adding entries the nominal model has zero.
    pattern_a: Option<DMatrix<f64>>,
    pattern_b: Option<DMatrix<f64>>,
    q: bool,
    r: bool,
    qf: bool,
    per_stage: bool,
}

impl RuntimePlan {
    /// At least one run-time feature; patterns on a few nominal zeros.
    fn draw(rng: &mut impl Rng, plan: &Plan) -> RuntimePlan {
        loop {
            let model = rng.random_bool(0.8);
            let (a, b) = if model {
                match rng.random_range(0..4) {
                    0 => (true, false),
                    1 => (false, true),
                    _ => (true, true),
                }
            } else {
                (false, false)
            };
            let extra = |rng: &mut dyn rand::RngCore, m: &DMatrix<f64>, on: bool| {
                (on && m.iter().any(|&x| x == 0.0) && rng.random_bool(0.4)).then(|| {
                    m.map(|x| {
                        if x == 0.0 && rng.random_bool(0.3) {
                            1.0
                        } else {
                            0.0
                        }
                    })
                })
            };
            let pattern_a = extra(rng, &plan.a, a);
            let pattern_b = extra(rng, &plan.b, b);
            let diagonal = |w: &Weight| matches!(w, Weight::Diagonal(_));
            let rt = RuntimePlan {
                a,
                b,
                time_varying: model && rng.random_bool(0.6),
                pattern_a,
                pattern_b,
                q: diagonal(&plan.q) && rng.random_bool(0.4),
                r: diagonal(&plan.r) && rng.random_bool(0.4),
                qf: plan.qf.as_ref().is_some_and(diagonal) && rng.random_bool(0.4),
                per_stage: plan.tracking != Some(false) && rng.random_bool(0.5),
            };
            if rt.a || rt.b || rt.q || rt.r || rt.qf || rt.per_stage {
                return rt;
            }
        }
    }
}

/// Stage width (states of all axes) above which three quarters of the
/// specs are narrowed.
const WIDE: usize = 12;

/// A number rounded to 4 decimals (readable files).
fn nice(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    nice(rng.random_range(lo..=hi))
}

/// `10^U(lo, hi)`, 3 significant digits.
fn log_uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    let x = 10f64.powf(rng.random_range(lo..=hi));
    let digits = 10f64.powi(2 - x.log10().floor() as i32);
    (x * digits).round() / digits
}
