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

use fastmpc_codegen::spec::model::{input_rate, zero_order_hold};
use fastmpc_codegen::spec::problem::DiscreteModel;
use fastmpc_codegen::{Params, Problem, StructuredQp};
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use toml::{Table, Value};

use crate::{random_params, seeded};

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

impl Plan {
    fn draw(rng: &mut impl Rng, seed: u64, family: Family, options: &SpecOptions) -> Plan {
        let edge = match rng.random_range(0..16) {
            0 => Some(Edge::HorizonOne),
            1 => Some(Edge::OneState),
            2 => Some(Edge::ManyTerminalRows),
            3 => Some(Edge::UnweightedFreeState),
            _ => None,
        };
        let one_state = edge == Some(Edge::OneState);
        let axes = if one_state {
            1
        } else {
            match rng.random_range(0..20) {
                0..12 => 1,
                12..17 => 2,
                _ => 3,
            }
        };
        let n = if one_state {
            1
        } else {
            rng.random_range(1..=8)
        };
        let m = rng.random_range(1..=4);
        let input_rate = !one_state && rng.random_bool(0.5);
        // Most wide problems are narrowed: the cost of describing one grows
        // with the cube of its stage width (seconds for 3 x 12 states).
        let width = |n: usize| axes * (n + if input_rate { m } else { 0 });
        let n = if width(n) > WIDE && rng.random_bool(0.75) {
            let room = (WIDE / axes).saturating_sub(if input_rate { m } else { 0 });
            rng.random_range(1..=room.clamp(1, n))
        } else {
            n
        };
        let horizon = if edge == Some(Edge::HorizonOne) {
            1
        } else {
            // Skewed towards short horizons (cost), T = 60 still drawn.
            1 + (59.0 * rng.random::<f64>().powi(2)).round() as usize
        };
        // A run-time model is discrete (the user discretises).
        let continuous = !options.runtime && rng.random_bool(0.5);
        let (a, b, dt) = if continuous {
            let dt = uniform(rng, 0.01, 0.2);
            let (a, b) = continuous_model(rng, n, m);
            (a, b, Some(dt))
        } else {
            let (a, b) = discrete_model(rng, n, m);
            (a, b, None)
        };
        let (a, b) = bounded_growth(a, b, dt, horizon);
        let c = rng.random_bool(0.4).then(|| output_rows(rng, n));

        let write_names = rng.random_bool(0.7);
        let (states, inputs): (Vec<String>, Vec<String>) = if write_names {
            (
                (0..n).map(|i| format!("s{i}")).collect(),
                (0..m).map(|j| format!("i{j}")).collect(),
            )
        } else {
            (
                (0..n).map(|i| format!("x{}", i + 1)).collect(),
                (0..m).map(|j| format!("u{}", j + 1)).collect(),
            )
        };
        // Suffixes of their own now and then, also for one axis (which
        // then suffixes its names).
        let axis_names = rng.random_bool(0.2).then(|| {
            ["n", "e", "d"][..axes]
                .iter()
                .map(|s| s.to_string())
                .collect()
        });
        let write_axes = axes > 1 || rng.random_bool(0.1);

        let free_state = (edge == Some(Edge::UnweightedFreeState)).then(|| rng.random_range(0..n));
        let nxa = n + if input_rate { m } else { 0 };
        let q = state_weight(rng, nxa, free_state);
        let qf = match rng.random_range(0..10) {
            0..4 => None,
            4..7 => Some(state_weight(rng, nxa, free_state)),
            _ => Some(q_plus_rank_one(rng, &q, free_state)),
        };
        let r = input_weight(rng, m);
        let tracking = match rng.random_range(0..10) {
            0..2 => None,
            2..8 => Some(true),
            _ => Some(false),
        };
        let solver = rng.random_bool(0.85).then(|| solver_settings(rng, options));

        let mut plan = Plan {
            family,
            edge,
            name: format!("random_{seed}"),
            horizon,
            dt,
            a,
            b,
            c,
            input_rate,
            axes,
            write_axes,
            axis_names,
            write_names,
            states,
            inputs,
            q,
            qf,
            r,
            tracking,
            boxes: Vec::new(),
            polytopes: Vec::new(),
            terminal: Vec::new(),
            solver: solver.or_else(|| {
                options.factorization.as_ref().map(|f| SolverPlan {
                    factorization: Some(f.clone()),
                    ..SolverPlan::default()
                })
            }),
            free_state,
            runtime: None,
        };
        if options.runtime {
            plan.runtime = Some(RuntimePlan::draw(rng, &plan));
        }
        let mut bounded = vec![vec![Bounded::default(); plan.axis_vars().len()]; axes];
        plan.draw_boxes(rng, &mut bounded);
        plan.draw_polytopes(rng, &mut bounded);
        plan.draw_terminal(rng, &bounded);
        plan
    }

    /// Axis-level variables: plant states, remembered inputs, decisions.
    fn axis_vars(&self) -> Vec<(String, Kind)> {
        let mut vars: Vec<(String, Kind)> = self
            .states
            .iter()
            .map(|s| (s.clone(), Kind::Plant))
            .collect();
        if self.input_rate {
            vars.extend(self.inputs.iter().map(|u| (u.clone(), Kind::Remembered)));
            vars.extend(
                self.inputs
                    .iter()
                    .map(|u| (format!("d{u}"), Kind::Decision)),
            );
        } else {
            vars.extend(self.inputs.iter().map(|u| (u.clone(), Kind::Decision)));
        }
        vars
    }

    /// Whether names carry an axis suffix.
    fn suffixed(&self) -> bool {
        self.axes > 1 || self.axis_names.is_some()
    }

    fn axis_suffix(&self, axis: usize) -> String {
        match &self.axis_names {
            Some(names) => names[axis].clone(),
            None => ["x", "y", "z"][axis].to_string(),
        }
    }

    /// The name of axis-level variable `name` on `axis` (None: every axis).
    fn full_name(&self, name: &str, axis: Option<usize>) -> String {
        match axis {
            Some(ax) if self.suffixed() => format!("{name}_{}", self.axis_suffix(ax)),
            _ => name.to_string(),
        }
    }

    /// Which axes a box, polytope or terminal row goes on: all (one
    /// unsuffixed name), or one.
    fn draw_axes(&self, rng: &mut impl Rng) -> Option<usize> {
        (self.axes > 1 && rng.random_bool(0.3)).then(|| rng.random_range(0..self.axes))
    }

    fn soft(rng: &mut impl Rng) -> Soft {
        match rng.random_range(0..4) {
            0 => Soft {
                rho1: uniform(rng, 1.0, 100.0),
                rho2: 0.0,
            },
            1 => Soft {
                rho1: 0.0,
                rho2: uniform(rng, 1.0, 1000.0),
            },
            _ => Soft {
                rho1: uniform(rng, 1.0, 100.0),
                rho2: uniform(rng, 1.0, 1000.0),
            },
        }
    }

    fn draw_boxes(&mut self, rng: &mut impl Rng, bounded: &mut [Vec<Bounded>]) {
        let vars = self.axis_vars();
        let comparable = self.family == Family::Comparable;
        for (v, (name, kind)) in vars.iter().enumerate() {
            if self.free_state == Some(v) {
                continue;
            }
            let p_box = match kind {
                Kind::Plant => 0.5,
                Kind::Remembered => 0.6,
                Kind::Decision => 0.7,
            };
            if !rng.random_bool(p_box) {
                continue;
            }
            let axis = self.draw_axes(rng);
            let axes: Vec<usize> = match axis {
                Some(ax) => vec![ax],
                None => (0..self.axes).collect(),
            };
            // Hard rows of a comparable spec only on inputs; runtime hard
            // boxes on decisions only there.
            let hard_allowed = !comparable || *kind != Kind::Plant;
            let choice = rng.random_range(0..10);
            let (lower, upper, soft) = if !hard_allowed || choice < 3 {
                // soft: fixed or at run time, one or both sides
                let (l, u) = soft_interval(rng);
                let runtime = rng.random_bool(0.3);
                let side = |x: f64| {
                    if runtime {
                        Bound::Runtime
                    } else {
                        Bound::Fixed(x)
                    }
                };
                let (lower, upper) = match rng.random_range(0..5) {
                    0 => (Some(side(l)), None),
                    1 => (None, Some(side(u))),
                    _ => (Some(side(l)), Some(side(u))),
                };
                (lower, upper, Some(Self::soft(rng)))
            } else if choice < 5 && (!comparable || *kind == Kind::Decision) {
                // hard at run time: a band around the start (random_params)
                let (lower, upper) = match rng.random_range(0..4) {
                    0 => (Some(Bound::Runtime), None),
                    1 => (None, Some(Bound::Runtime)),
                    _ => (Some(Bound::Runtime), Some(Bound::Runtime)),
                };
                (lower, upper, None)
            } else {
                // hard, fixed: with 0 strictly inside for comparable specs
                let (l, u) = if comparable || rng.random_bool(0.7) {
                    (-uniform(rng, 0.1, 3.0), uniform(rng, 0.1, 3.0))
                } else {
                    let l = uniform(rng, -3.0, 2.9);
                    (l, nice(l + rng.random_range(0.1..=3.0)))
                };
                let (lower, upper) = match rng.random_range(0..6) {
                    0 => (Some(Bound::Fixed(l)), None),
                    1 => (None, Some(Bound::Fixed(u))),
                    _ => (Some(Bound::Fixed(l)), Some(Bound::Fixed(u))),
                };
                (lower, upper, None)
            };
            // Outside the comparable family (where every hard box holds 0) a
            // hard box never meets another on the same variable: a run-time
            // band might miss the other's interior, and two fixed boxes drawn
            // apart need not overlap (the deliberate overlapping second box
            // is added below).
            let clash = axes.iter().any(|&ax| {
                let b = &bounded[ax][v];
                b.runtime_hard || b.hard_lower.is_some() || b.hard_upper.is_some()
            });
            if soft.is_none() && clash && !comparable {
                continue;
            }
            let mut on = vec![self.full_name(name, axis)];
            // Sometimes a list: another unboxed variable of the same kind.
            if rng.random_bool(0.2)
                && let Some((w, (other, _))) = vars.iter().enumerate().find(|(w, (_, k))| {
                    *w > v
                        && k == kind
                        && self.free_state != Some(*w)
                        && axes.iter().all(|&ax| !bounded[ax][*w].any_row)
                })
            {
                on.push(self.full_name(other, axis));
                for &ax in &axes {
                    record(&mut bounded[ax][w], lower, upper, soft);
                }
            }
            for &ax in &axes {
                record(&mut bounded[ax][v], lower, upper, soft);
            }
            self.boxes.push(BoxPlan {
                on,
                lower,
                upper,
                soft,
            });
            // Now and then a second hard box that overlaps the first.
            if let (None, Some(Bound::Fixed(l)), Some(Bound::Fixed(u))) = (soft, lower, upper)
                && !comparable
                && rng.random_bool(0.1)
            {
                let l2 = nice(l + 0.5 * (u - l) * rng.random::<f64>());
                let u2 = nice(u + rng.random::<f64>());
                if l2 < u2 && l2 < u {
                    for &ax in &axes {
                        record(
                            &mut bounded[ax][v],
                            Some(Bound::Fixed(l2)),
                            Some(Bound::Fixed(u2)),
                            None,
                        );
                    }
                    self.boxes.push(BoxPlan {
                        on: vec![self.full_name(name, axis)],
                        lower: Some(Bound::Fixed(l2)),
                        upper: Some(Bound::Fixed(u2)),
                        soft: None,
                    });
                }
            }
        }
    }

    fn draw_polytopes(&mut self, rng: &mut impl Rng, bounded: &mut [Vec<Bounded>]) {
        if !rng.random_bool(0.3) {
            return;
        }
        let vars = self.axis_vars();
        let candidates: Vec<usize> = (0..vars.len())
            .filter(|&v| vars[v].1 != Kind::Decision && self.free_state != Some(v))
            .collect();
        if candidates.is_empty() {
            return;
        }
        for _ in 0..rng.random_range(1..=2) {
            let axis = self.draw_axes(rng);
            let count = rng.random_range(1..=candidates.len().min(3));
            let mut chosen = candidates.clone();
            shuffle(rng, &mut chosen);
            chosen.truncate(count);
            let soft = (self.family == Family::Comparable || rng.random_bool(0.6))
                .then(|| Self::soft(rng));
            for (ax, on_axis) in bounded.iter_mut().enumerate() {
                if axis.is_none_or(|a| a == ax) {
                    for &v in &chosen {
                        on_axis[v].any_row = true;
                    }
                }
            }
            self.polytopes.push(PolytopePlan {
                on: chosen
                    .iter()
                    .map(|&v| self.full_name(&vars[v].0, axis))
                    .collect(),
                rows: rng.random_range(1..=6),
                soft,
            });
        }
    }

    /// The discrete model of one axis, augmented in input-rate form.
    fn axis_model(&self) -> DiscreteModel {
        let (a, b) = match self.dt {
            Some(dt) => zero_order_hold(&self.a, &self.b, dt),
            None => (self.a.clone(), self.b.clone()),
        };
        let model = DiscreteModel {
            c: DMatrix::zeros(0, a.ncols()),
            a,
            b,
        };
        if self.input_rate {
            input_rate(&model)
        } else {
            model
        }
    }

    fn draw_terminal(&mut self, rng: &mut impl Rng, bounded: &[Vec<Bounded>]) {
        let many = self.edge == Some(Edge::ManyTerminalRows);
        if !many && !rng.random_bool(0.35) {
            return;
        }
        let model = self.axis_model();
        let reach = reachability(&model, self.horizon);
        let largest = (0..reach.nrows())
            .map(|i| reach.row(i).norm())
            .fold(0.0, f64::max);
        let vars = self.axis_vars();
        let mut candidates: Vec<usize> = (0..model.a.nrows())
            .filter(|&v| self.free_state != Some(v))
            .collect();
        shuffle(rng, &mut candidates);
        if !many {
            candidates.truncate(rng.random_range(1..=3));
        }
        // Per axis, the reachability rows taken (orthonormalised).
        let mut basis: Vec<Vec<DVector<f64>>> = vec![Vec::new(); self.axes];
        let comparable = self.family == Family::Comparable;
        for v in candidates {
            let axis = if many { None } else { self.draw_axes(rng) };
            let axes: Vec<usize> = match axis {
                Some(ax) => vec![ax],
                None => (0..self.axes).collect(),
            };
            let row = reach.row(v).transpose();
            let residuals: Vec<DVector<f64>> = axes
                .iter()
                .map(|&ax| {
                    let mut r = row.clone();
                    for e in &basis[ax] {
                        r -= e * e.dot(&r);
                    }
                    r
                })
                .collect();
            if residuals.iter().any(|r| r.norm() < 1e-3 * largest) || largest == 0.0 {
                continue;
            }
            // A value strictly inside every hard box on the state (0 for
            // comparable specs: there the only hard state boxes are on
            // remembered inputs, around 0).
            let (mut lo, mut hi) = (-1.0f64, 1.0f64);
            for &ax in &axes {
                let b = bounded[ax][v];
                if b.runtime_hard {
                    lo = f64::NAN; // a run-time band: no value is known to be inside
                }
                if let Some(l) = b.hard_lower {
                    lo = lo.max(l);
                }
                if let Some(u) = b.hard_upper {
                    hi = hi.min(u);
                }
            }
            if lo.is_nan() || lo >= hi {
                continue;
            }
            let value = if comparable {
                if !(lo < 0.0 && 0.0 < hi) {
                    continue;
                }
                if rng.random_bool(0.5) {
                    None
                } else {
                    Some(0.0)
                }
            } else {
                let x = nice(lo + (hi - lo) * rng.random_range(0.1..=0.9));
                if !(lo < x && x < hi) {
                    continue;
                }
                Some(x)
            };
            for (&ax, r) in axes.iter().zip(residuals) {
                let norm = r.norm();
                basis[ax].push(r / norm);
            }
            self.terminal.push(TerminalPlan {
                on: vec![self.full_name(&vars[v].0, axis)],
                value,
            });
        }
    }

    fn summary(&self) -> String {
        let n = self.states.len();
        let m = self.inputs.len();
        let zeros = (0..self.q_size())
            .filter(|&i| self.q.diagonal(i) == 0.0)
            .count();
        format!(
            "{:?}{} {} x ({n} states, {m} inputs), T = {}, {}{}, Q {} ({zeros} zero diagonal), {} boxes, {} polytope groups, {} terminal rows",
            self.family,
            self.edge.map(|e| format!(" {e:?}")).unwrap_or_default(),
            self.axes,
            self.horizon,
            if self.dt.is_some() {
                "continuous"
            } else {
                "discrete"
            },
            if self.input_rate { ", input rate" } else { "" },
            match self.q {
                Weight::Diagonal(_) => "diagonal",
                Weight::Full(_) => "full",
            },
            self.boxes.len(),
            self.polytopes.len(),
            self.terminal.len(),
        ) + &self
            .runtime
            .as_ref()
            .map(|rt| {
                format!(
                    ", run time: a {} b {} time-varying {} q {} r {} qf {} per-stage reference {}",
                    rt.a, rt.b, rt.time_varying, rt.q, rt.r, rt.qf, rt.per_stage
                )
            })
            .unwrap_or_default()
    }

    fn q_size(&self) -> usize {
        self.states.len()
            + if self.input_rate {
                self.inputs.len()
            } else {
                0
            }
    }

    /// The spec file, written by the toml crate from a table.
    fn toml(&self) -> String {
        let mut file = Table::new();
        file.insert("name".into(), self.name.clone().into());
        file.insert("horizon".into(), integer(self.horizon));

        let mut model = Table::new();
        match self.dt {
            Some(dt) => {
                model.insert("kind".into(), "continuous".into());
                model.insert("dt".into(), dt.into());
            }
            None => {
                model.insert("kind".into(), "discrete".into());
            }
        }
        model.insert("a".into(), matrix(&self.a));
        model.insert("b".into(), matrix(&self.b));
        if let Some(c) = &self.c {
            model.insert("c".into(), matrix(c));
        }
        if self.write_names {
            model.insert("states".into(), strings(&self.states));
            model.insert("inputs".into(), strings(&self.inputs));
        }
        if self.input_rate {
            model.insert("input_rate".into(), true.into());
        }
        if self.write_axes {
            model.insert("axes".into(), integer(self.axes));
        }
        if let Some(names) = &self.axis_names {
            model.insert("axis_names".into(), strings(names));
        }
        let rt = self.runtime.clone().unwrap_or_default();
        let keys = |list: &[(bool, &str)]| -> Option<Value> {
            let on: Vec<String> = list
                .iter()
                .filter(|(b, _)| *b)
                .map(|(_, k)| k.to_string())
                .collect();
            (!on.is_empty()).then(|| strings(&on))
        };
        if let Some(v) = keys(&[(rt.a, "a"), (rt.b, "b")]) {
            model.insert("runtime".into(), v);
        }
        if rt.time_varying {
            model.insert("time_varying".into(), true.into());
        }
        for (key, p) in [("pattern_a", &rt.pattern_a), ("pattern_b", &rt.pattern_b)] {
            if let Some(p) = p {
                model.insert(key.into(), matrix(p));
            }
        }
        file.insert("model".into(), model.into());

        let mut cost = Table::new();
        cost.insert("q".into(), self.q.toml());
        cost.insert("r".into(), self.r.toml());
        if let Some(qf) = &self.qf {
            cost.insert("qf".into(), qf.toml());
        }
        if let Some(tracking) = self.tracking {
            cost.insert("tracking".into(), tracking.into());
        }
        if let Some(v) = keys(&[(rt.q, "q"), (rt.r, "r"), (rt.qf, "qf")]) {
            cost.insert("runtime".into(), v);
        }
        if rt.per_stage {
            cost.insert("reference".into(), "per_stage".into());
        }
        file.insert("cost".into(), cost.into());

        let boxes: Vec<Value> = self
            .boxes
            .iter()
            .map(|b| {
                let mut t = Table::new();
                t.insert("on".into(), names(&b.on));
                for (key, bound) in [("lower", b.lower), ("upper", b.upper)] {
                    match bound {
                        Some(Bound::Fixed(x)) => t.insert(key.into(), x.into()),
                        Some(Bound::Runtime) => t.insert(key.into(), "runtime".into()),
                        None => None,
                    };
                }
                if let Some(soft) = b.soft {
                    t.insert("soft".into(), soft_table(soft));
                }
                t.into()
            })
            .collect();
        let polytopes: Vec<Value> = self
            .polytopes
            .iter()
            .map(|p| {
                let mut t = Table::new();
                t.insert("on".into(), names(&p.on));
                t.insert("rows".into(), integer(p.rows));
                if let Some(soft) = p.soft {
                    t.insert("soft".into(), soft_table(soft));
                }
                t.into()
            })
            .collect();
        let terminal: Vec<Value> = self
            .terminal
            .iter()
            .map(|row| {
                let mut t = Table::new();
                t.insert("on".into(), names(&row.on));
                if let Some(v) = row.value {
                    t.insert("value".into(), v.into());
                }
                t.into()
            })
            .collect();
        for (key, list) in [
            ("boxes", boxes),
            ("polytopes", polytopes),
            ("terminal", terminal),
        ] {
            if !list.is_empty() {
                file.insert(key.into(), Value::Array(list));
            }
        }

        if let Some(s) = &self.solver {
            let mut t = Table::new();
            let mut put = |key: &str, v: Option<Value>| {
                if let Some(v) = v {
                    t.insert(key.into(), v);
                }
            };
            put("iterations", s.iterations.map(integer));
            put("kappa", s.kappa.map(Value::from));
            put("alpha", s.alpha.map(Value::from));
            put("beta", s.beta.map(Value::from));
            put("max_backtracks", s.max_backtracks.map(integer));
            put("warm_start", s.warm_start.map(Value::from));
            put("factorization", s.factorization.as_deref().map(Value::from));
            file.insert("solver".into(), t.into());
        }
        toml::to_string(&file).expect("a table of numbers, strings and tables serialises")
    }
}

fn record(b: &mut Bounded, lower: Option<Bound>, upper: Option<Bound>, soft: Option<Soft>) {
    b.any_row = true;
    if soft.is_some() {
        return;
    }
    for (bound, is_upper) in [(lower, false), (upper, true)] {
        match bound {
            Some(Bound::Fixed(x)) if is_upper => {
                b.hard_upper = Some(b.hard_upper.map_or(x, |u| u.min(x)));
            }
            Some(Bound::Fixed(x)) => {
                b.hard_lower = Some(b.hard_lower.map_or(x, |l| l.max(x)));
            }
            Some(Bound::Runtime) => b.runtime_hard = true,
            None => {}
        }
    }
}

/// A soft box's interval: anywhere, of width 0 to 4.
fn soft_interval(rng: &mut impl Rng) -> (f64, f64) {
    let centre = uniform(rng, -1.0, 1.0);
    let half = uniform(rng, 0.0, 2.0);
    (nice(centre - half), nice(centre + half))
}

fn shuffle<T>(rng: &mut impl Rng, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.random_range(0..=i));
    }
}

/// A continuous model: a chain of integrators with a random last row (the
/// issue's example), a random sparse matrix, or a diagonal one.
fn continuous_model(rng: &mut impl Rng, n: usize, m: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = match rng.random_range(0..3) {
        0 => DMatrix::from_fn(n, n, |i, j| {
            if j == i + 1 {
                1.0
            } else if i == n - 1 {
                uniform(rng, -2.0, 0.5)
            } else {
                0.0
            }
        }),
        1 => DMatrix::from_fn(n, n, |_, _| {
            if rng.random_bool(0.4) {
                uniform(rng, -2.0, 2.0)
            } else {
                0.0
            }
        }),
        _ => DMatrix::from_fn(
            n,
            n,
            |i, j| {
                if i == j { uniform(rng, -3.0, 0.5) } else { 0.0 }
            },
        ),
    };
    (a, input_matrix(rng, n, m, 2.0))
}

/// A discrete model: a scaled identity with random couplings, or a random
/// matrix scaled to a 1-norm (a bound on its spectral radius) of 0.5 to 1.05.
fn discrete_model(rng: &mut impl Rng, n: usize, m: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = if rng.random_bool(0.5) {
        let d = uniform(rng, 0.5, 1.02);
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                d
            } else if rng.random_bool(0.4) {
                uniform(rng, -0.3, 0.3)
            } else {
                0.0
            }
        })
    } else {
        let raw = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..=1.0));
        let norm = induced_one_norm(&raw).max(1e-3);
        let radius = rng.random_range(0.5..=1.05);
        raw.map(|x| nice(x * radius / norm))
    };
    (a, input_matrix(rng, n, m, 1.0))
}

/// B with about half its entries non-zero and every column non-zero.
fn input_matrix(rng: &mut impl Rng, n: usize, m: usize, size: f64) -> DMatrix<f64> {
    let mut b = DMatrix::from_fn(n, m, |_, _| {
        if rng.random_bool(0.5) {
            uniform(rng, -size, size)
        } else {
            0.0
        }
    });
    for j in 0..m {
        if b.column(j).iter().all(|&x| x == 0.0) {
            let i = rng.random_range(0..n);
            b[(i, j)] = uniform(rng, 0.1, size);
        }
    }
    b
}

/// Output rows of one axis: 1 to 3, each with a non-zero entry.
fn output_rows(rng: &mut impl Rng, n: usize) -> DMatrix<f64> {
    let p = rng.random_range(1..=n.min(3));
    let mut c = DMatrix::from_fn(p, n, |_, _| {
        if rng.random_bool(0.3) {
            uniform(rng, -1.0, 1.0)
        } else {
            0.0
        }
    });
    for i in 0..p {
        if c.row(i).iter().all(|&x| x == 0.0) {
            c[(i, i.min(n - 1))] = 1.0;
        }
    }
    c
}

/// Damp the model until `||A^T||_1 <= 1e3` (continuous: shift A by -0.3 I;
/// discrete: scale A by 0.9), so that the states stay moderate over the horizon.
fn bounded_growth(
    mut a: DMatrix<f64>,
    b: DMatrix<f64>,
    dt: Option<f64>,
    horizon: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    for _ in 0..100 {
        let ad = match dt {
            Some(dt) => zero_order_hold(&a, &b, dt).0,
            None => a.clone(),
        };
        let mut power = DMatrix::identity(n, n);
        for _ in 0..horizon {
            power = &power * &ad;
        }
        if induced_one_norm(&power) <= 1e3 {
            break;
        }
        a = match dt {
            Some(_) => a.map_with_location(|i, j, x| if i == j { nice(x - 0.3) } else { x }),
            None => a.map(|x| nice(0.9 * x)),
        };
    }
    (a, b)
}

fn induced_one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Q or Qf of one axis: a diagonal with zeros on about a third of the
/// states, or a full `L L' + D` (L of random rank, D with zeros). The free
/// state of [`Edge::UnweightedFreeState`] gets a zero row and column.
fn state_weight(rng: &mut impl Rng, n: usize, free: Option<usize>) -> Weight {
    if rng.random_bool(0.65) {
        Weight::Diagonal(
            (0..n)
                .map(|i| {
                    if free == Some(i) || rng.random_bool(0.3) {
                        0.0
                    } else {
                        uniform(rng, 0.01, 5.0)
                    }
                })
                .collect(),
        )
    } else {
        let rank = rng.random_range(1..=n);
        let l = DMatrix::from_fn(n, rank, |i, _| {
            if free == Some(i) {
                0.0
            } else {
                uniform(rng, -1.0, 1.0)
            }
        });
        let d: Vec<f64> = (0..n)
            .map(|i| {
                if free == Some(i) || rng.random_bool(0.5) {
                    0.0
                } else {
                    uniform(rng, 0.01, 2.0)
                }
            })
            .collect();
        Weight::Full(gram(&l, &d))
    }
}

/// `Q + v v'` as a full matrix (v zero on the free state).
fn q_plus_rank_one(rng: &mut impl Rng, q: &Weight, free: Option<usize>) -> Weight {
    let n = match q {
        Weight::Diagonal(d) => d.len(),
        Weight::Full(m) => m.nrows(),
    };
    let v = DMatrix::from_fn(n, 1, |i, _| {
        if free == Some(i) {
            0.0
        } else {
            uniform(rng, -0.5, 0.5)
        }
    });
    let base = match q {
        Weight::Diagonal(d) => DMatrix::from_diagonal(&DVector::from_column_slice(d)),
        Weight::Full(m) => m.clone(),
    };
    let mut out = gram(&v, &vec![0.0; n]);
    out += base;
    Weight::Full(out)
}

/// R of one axis: a positive diagonal, or `L L' + D` with `D > 0`.
fn input_weight(rng: &mut impl Rng, m: usize) -> Weight {
    if m == 1 || rng.random_bool(0.7) {
        Weight::Diagonal((0..m).map(|_| uniform(rng, 0.05, 3.0)).collect())
    } else {
        let l = DMatrix::from_fn(m, m, |_, _| uniform(rng, -1.0, 1.0));
        let d: Vec<f64> = (0..m).map(|_| uniform(rng, 0.05, 1.0)).collect();
        Weight::Full(gram(&l, &d))
    }
}

/// `L L' + diag(d)`, exactly symmetric (each entry is one sum in one order).
fn gram(l: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    let n = l.nrows();
    let mut g = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let mut s = if i == j { d[i] } else { 0.0 };
            for k in 0..l.ncols() {
                s += l[(i, k)] * l[(j, k)];
            }
            g[(i, j)] = s;
            g[(j, i)] = s;
        }
    }
    g
}

fn solver_settings(rng: &mut impl Rng, options: &SpecOptions) -> SolverPlan {
    let mut key = |p: f64| rng.random_bool(p);
    let (iterations, kappa, alpha, beta, backtracks, warm) =
        (key(0.8), key(0.8), key(0.5), key(0.5), key(0.5), key(0.5));
    SolverPlan {
        iterations: iterations.then(|| {
            if rng.random_bool(0.1) {
                100
            } else {
                rng.random_range(1..=30)
            }
        }),
        kappa: kappa.then(|| log_uniform(rng, -4.0, -0.5)),
        alpha: alpha.then(|| uniform(rng, 0.001, 0.49)),
        beta: beta.then(|| uniform(rng, 0.3, 0.97)),
        max_backtracks: backtracks.then(|| rng.random_range(1..=60)),
        warm_start: warm.then(|| rng.random_bool(0.7)),
        factorization: options.factorization.clone(),
    }
}

/// Rows of the reachability matrix `[A^(T-1) B ... A B B]`: row i is how
/// the inputs move x_i(T).
fn reachability(model: &DiscreteModel, horizon: usize) -> DMatrix<f64> {
    let (n, m) = (model.a.nrows(), model.b.ncols());
    let mut reach = DMatrix::zeros(n, horizon * m);
    let mut block = model.b.clone();
    for k in (0..horizon).rev() {
        reach.view_mut((0, k * m), (n, m)).copy_from(&block);
        block = &model.a * block;
    }
    reach
}

// ---- TOML values -------------------------------------------------------------

fn integer(n: usize) -> Value {
    Value::Integer(n as i64)
}

fn numbers(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|&x| x.into()).collect())
}

fn matrix(m: &DMatrix<f64>) -> Value {
    Value::Array(
        m.row_iter()
            .map(|r| numbers(&r.iter().copied().collect::<Vec<_>>()))
            .collect(),
    )
}

fn strings(v: &[String]) -> Value {
    Value::Array(v.iter().map(|s| s.clone().into()).collect())
}

/// One name as a string, several as an array.
fn names(on: &[String]) -> Value {
    match on {
        [one] => one.clone().into(),
        _ => strings(on),
    }
}

fn soft_table(s: Soft) -> Value {
    let mut t = Table::new();
    t.insert("rho1".into(), s.rho1.into());
    t.insert("rho2".into(), s.rho2.into());
    t.into()
}
