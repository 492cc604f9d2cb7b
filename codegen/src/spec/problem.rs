//! The validated problem: one discrete model, the horizon, the cost, and every
//! inequality row of every stage with its structure (which entries are
//! non-zero, which values are fixed, which arrive at run time).
//!
//! Decision vector, ordered by stage (docs/method.md section 1):
//! `z = (du(0), x(1), du(1), ..., du(T-1), x(T))`. Grouped into Phi blocks
//! (Wang and Boyd): stage 0 holds `du(0)`, stage k in 1..T holds `(x(k), du(k))`,
//! stage T holds `x(T)`. Concatenating the stage blocks gives `z`.

use nalgebra::{DMatrix, DVector};

pub use crate::algorithm::{Factorization, PRIMAL_FLOOR_FACTOR, Precision, StatusCode};

/// Solver settings (docs/method.md section 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Newton iterations per solve.
    pub iterations: usize,
    /// Barrier weight.
    pub kappa: f64,
    /// Line search: sufficient decrease of the residual norm.
    pub alpha: f64,
    /// Line search: step shrink factor.
    pub beta: f64,
    /// Line search: most shrinks in each of its two phases.
    pub max_backtracks: usize,
    /// Start each solve from the previous solution shifted by one stage.
    pub warm_start: bool,
    /// How the Newton system is factored.
    pub factorization: Factorization,
    /// Largest `||r_p||` (dynamics and terminal rows) of a returned point
    /// whose status is good; above it, and above the rounding floor of the
    /// solver's precision ([`Precision::primal_floor`]), the status is
    /// `PrimalResidual`.
    pub primal_tolerance: f64,
    /// The floating-point type the generated solver computes in.
    pub precision: Precision,
    /// Fuse each product used once by an addition into one fused
    /// multiply-add, rounded once (`describe/fuse.rs`).
    pub fma: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            iterations: 6,
            kappa: 0.01,
            alpha: 0.01,
            beta: 0.9,
            max_backtracks: 30,
            warm_start: true,
            factorization: Factorization::Auto,
            primal_tolerance: 1e-6,
            precision: Precision::F64,
            fma: false,
        }
    }
}

/// The discrete model `x(k+1) = A x(k) + B du(k) + w`, `r(k) = C x(k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
}

impl DiscreteModel {
    pub fn nx(&self) -> usize {
        self.a.nrows()
    }
    pub fn nu(&self) -> usize {
        self.b.ncols()
    }
}

/// Penalty of a soft row: `rho1 * s + rho2 * s^2`, `s >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Softness {
    pub rho1: f64,
    pub rho2: f64,
}

/// A variable of a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Var {
    /// State `x_i(k)`.
    State(usize),
    /// Decision `du_j(k)` (the input itself when not in input-rate form).
    Input(usize),
}

/// Where a number of a row comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// Known when the solver is generated.
    Fixed(f64),
    /// The run-time box bound `Params::bounds[slot]` (same at every stage).
    Bound { slot: usize, negate: bool },
    /// Polytope group `group`, row `row`: coefficient `col` (of `PolytopeGroup::states`)
    /// or the offset (`col == None`), given per stage at run time.
    Polytope {
        group: usize,
        row: usize,
        col: Option<usize>,
    },
}

/// One inequality row `sum coeff * var <= rhs` (soft: `<= rhs + s`).
#[derive(Debug, Clone, PartialEq)]
pub struct RowTemplate {
    /// Structurally non-zero coefficients.
    pub terms: Vec<(Var, Value)>,
    pub rhs: Value,
    pub soft: Option<Softness>,
    /// Human-readable origin, e.g. `upper bound on v_x`.
    pub label: String,
    /// Which stages (Phi blocks 0..=T) the row applies to.
    pub stages: StageSet,
}

/// Stages a row applies to. State rows live on x(1..=T); input rows on du(0..T).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageSet {
    /// Rows on states: stages 1..=T.
    States,
    /// Rows on inputs: stages 0..T.
    Inputs,
}

impl StageSet {
    pub fn contains(self, stage: usize, horizon: usize) -> bool {
        match self {
            StageSet::States => stage >= 1 && stage <= horizon,
            StageSet::Inputs => stage < horizon,
        }
    }
}

/// A run-time box bound slot: the named variable's lower or upper bound.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundSlot {
    pub label: String,
    pub var: Var,
    pub upper: bool,
}

/// A group of polytope rows on a subset of states, coefficients per stage at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct PolytopeGroup {
    pub states: Vec<usize>,
    pub rows: usize,
    pub soft: Option<Softness>,
}

/// Terminal equality `x_state(T) = value` (one row of `EF x(T) = eF`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalRow {
    pub state: usize,
    pub value: f64,
}

/// A validated problem: everything the solvers and generators need.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub name: String,
    pub model: DiscreteModel,
    pub horizon: usize,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub qf: DMatrix<f64>,
    /// Linear cost from a run-time target state (eq. 11).
    pub tracking: bool,
    pub rows: Vec<RowTemplate>,
    pub bound_slots: Vec<BoundSlot>,
    pub polytopes: Vec<PolytopeGroup>,
    pub terminal: Vec<TerminalRow>,
    pub settings: Settings,
    pub state_names: Vec<String>,
    pub input_names: Vec<String>,
    /// Number of stacked axes, and the states of one axis (`nx / axes`).
    pub axes: usize,
    /// Whether the model is in input-rate form (last input is a state).
    pub input_rate: bool,
    /// What of the model and the cost arrives at run time (all fixed by default).
    pub runtime: Runtime,
}

/// Which of the model's matrices, as the params file gives it: one axis's
/// discrete `A` (n by n) or `B` (n by m), before the input-rate augmentation
/// and the stacking of the axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModelMatrix {
    A,
    B,
}

/// Where an entry of the stacked, augmented `A` or `B` comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelEntry {
    /// Known when the solver is generated (a structural zero, an entry of a
    /// matrix the spec fixes, or a 1 of the input-rate augmentation).
    Fixed(f64),
    /// Entry `index` (row-major) of the run-time axis matrix `matrix`.
    Runtime { matrix: ModelMatrix, index: usize },
}

/// What arrives at run time beyond x0, w, the target, the bounds and the
/// polytope rows (`[model] runtime`, `time_varying`, `[cost] runtime`,
/// `reference`).
#[derive(Debug, Clone, PartialEq)]
pub struct Runtime {
    /// `A` arrives at run time.
    pub a: bool,
    /// `B` arrives at run time.
    pub b: bool,
    /// One `A(k)`, `B(k)` per stage k = 0..T-1 (else one per solve).
    pub time_varying: bool,
    /// One axis's sizes: the run-time `a` is `axis_nx` by `axis_nx`, `b`
    /// `axis_nx` by `axis_nu` (the model as written, before input-rate form).
    pub axis_nx: usize,
    pub axis_nu: usize,
    /// The written (nominal) axis `A` and `B`: the defaults of a solve's
    /// run-time matrices.
    pub nominal_a: DMatrix<f64>,
    pub nominal_b: DMatrix<f64>,
    /// Which entries of the run-time axis `A` and `B` may be non-zero
    /// (row-major): the nominal non-zeros and the spec's `pattern_a`,
    /// `pattern_b`. Every other entry must be exactly 0 at run time.
    pub pattern_a: Vec<bool>,
    pub pattern_b: Vec<bool>,
    /// The stacked, augmented `A` (nx by nx) and `B` (nx by nu), entry by
    /// entry (empty when neither is at run time).
    pub a_entries: Vec<Vec<ModelEntry>>,
    pub b_entries: Vec<Vec<ModelEntry>>,
    /// Diagonal weights at run time (one axis's diagonal, replicated over
    /// the axes): `q`, `r`, `qf` (`qf` only when the spec writes its own).
    pub q: bool,
    pub r: bool,
    pub qf: bool,
    /// The spec writes no `qf` and `q` is at run time: the terminal weight
    /// is the run-time `q`.
    pub qf_follows_q: bool,
    /// The target is one state per stage k = 1..=T (`reference = "per_stage"`).
    pub per_stage_reference: bool,
}

impl Default for Runtime {
    fn default() -> Self {
        Runtime {
            a: false,
            b: false,
            time_varying: false,
            axis_nx: 0,
            axis_nu: 0,
            nominal_a: DMatrix::zeros(0, 0),
            nominal_b: DMatrix::zeros(0, 0),
            pattern_a: Vec::new(),
            pattern_b: Vec::new(),
            a_entries: Vec::new(),
            b_entries: Vec::new(),
            q: false,
            r: false,
            qf: false,
            qf_follows_q: false,
            per_stage_reference: false,
        }
    }
}

impl Runtime {
    /// Whether anything of the model, the weights or the reference arrives at run time.
    pub fn any(&self) -> bool {
        self.model() || self.q || self.r || self.qf || self.per_stage_reference
    }

    /// Whether `A` or `B` arrives at run time.
    pub fn model(&self) -> bool {
        self.a || self.b
    }

    /// How many of a run-time matrix a solve takes: T when time-varying, else 1.
    pub fn model_stages(&self, horizon: usize) -> usize {
        if self.time_varying { horizon } else { 1 }
    }

    /// The stage of a run-time matrix that dynamics step `k` (0..T) reads.
    pub fn model_stage(&self, k: usize) -> usize {
        if self.time_varying { k } else { 0 }
    }

    /// Length of a run-time matrix, row-major.
    pub fn matrix_len(&self, m: ModelMatrix) -> usize {
        match m {
            ModelMatrix::A => self.axis_nx * self.axis_nx,
            ModelMatrix::B => self.axis_nx * self.axis_nu,
        }
    }

    /// The pattern of a run-time matrix.
    pub fn pattern(&self, m: ModelMatrix) -> &[bool] {
        match m {
            ModelMatrix::A => &self.pattern_a,
            ModelMatrix::B => &self.pattern_b,
        }
    }

    /// Whether matrix `m` arrives at run time.
    pub fn has(&self, m: ModelMatrix) -> bool {
        match m {
            ModelMatrix::A => self.a,
            ModelMatrix::B => self.b,
        }
    }
}

impl Problem {
    /// The run-time parameter of bound slot `slot`: `lower_<variable>` or
    /// `upper_<variable>`, and `..._2`, `..._3` for a second or third
    /// run-time bound on the same side of the same variable (a hard and a
    /// soft box, say), so every slot has its own name. The generated
    /// `Params` fields and the params file's `bounds` keys are these names.
    pub fn bound_param_name(&self, slot: usize) -> String {
        let s = &self.bound_slots[slot];
        let var = match s.var {
            Var::State(i) => &self.state_names[i],
            Var::Input(j) => &self.input_names[j],
        };
        let side = if s.upper { "upper" } else { "lower" };
        let before = self.bound_slots[..slot]
            .iter()
            .filter(|b| b.var == s.var && b.upper == s.upper)
            .count();
        match before {
            0 => format!("{side}_{var}"),
            n => format!("{side}_{var}_{}", n + 1),
        }
    }

    pub fn nx(&self) -> usize {
        self.model.nx()
    }

    /// The entry of the stacked `A` (`B`) in row `i`, column `j`: fixed, or
    /// a run-time one.
    pub fn model_entry(&self, m: ModelMatrix, i: usize, j: usize) -> ModelEntry {
        let (entries, fixed) = match m {
            ModelMatrix::A => (&self.runtime.a_entries, &self.model.a),
            ModelMatrix::B => (&self.runtime.b_entries, &self.model.b),
        };
        match entries.get(i).and_then(|r| r.get(j)) {
            Some(e) => *e,
            None => ModelEntry::Fixed(fixed[(i, j)]),
        }
    }

    /// The states of one axis (the run-time `q` is over them).
    pub fn axis_states(&self) -> usize {
        self.nx() / self.axes
    }

    /// The decisions of one axis (the run-time `r` is over them).
    pub fn axis_inputs(&self) -> usize {
        self.nu() / self.axes
    }
    pub fn nu(&self) -> usize {
        self.model.nu()
    }
    pub fn ny(&self) -> usize {
        self.model.c.nrows()
    }

    /// The variables of stage `k`'s Phi block, in z order.
    pub fn stage_vars(&self, k: usize) -> Vec<Var> {
        let mut v = Vec::new();
        if k >= 1 {
            v.extend((0..self.nx()).map(Var::State));
        }
        if k < self.horizon {
            v.extend((0..self.nu()).map(Var::Input));
        }
        v
    }

    /// Offset of stage `k`'s block in z.
    pub fn stage_offset(&self, k: usize) -> usize {
        if k == 0 {
            0
        } else {
            self.nu() + (k - 1) * (self.nx() + self.nu())
        }
    }

    /// Length of z.
    pub fn nz(&self) -> usize {
        self.horizon * (self.nx() + self.nu())
    }

    /// Equality rows: dynamics T*nx plus terminal rows.
    pub fn n_eq(&self) -> usize {
        self.horizon * self.nx() + self.terminal.len()
    }

    /// The inequality rows of stage `k`, in a fixed order.
    pub fn stage_rows(&self, k: usize) -> Vec<&RowTemplate> {
        self.rows
            .iter()
            .filter(|r| r.stages.contains(k, self.horizon))
            .collect()
    }

    /// Number of inequality rows over the horizon, and how many of them are soft.
    pub fn row_counts(&self) -> (usize, usize) {
        let mut hard = 0;
        let mut soft = 0;
        for k in 0..=self.horizon {
            for r in self.stage_rows(k) {
                if r.soft.is_some() {
                    soft += 1
                } else {
                    hard += 1
                }
            }
        }
        (hard, soft)
    }

    /// p in the bound `kappa * p` on suboptimality: every barrier term,
    /// slack positivity of the soft rows included (docs/method.md section 4).
    pub fn barrier_terms(&self) -> usize {
        let (hard, soft) = self.row_counts();
        hard + 2 * soft
    }

    /// `EF` as a matrix (terminal rows by nx).
    pub fn ef(&self) -> DMatrix<f64> {
        let mut ef = DMatrix::zeros(self.terminal.len(), self.nx());
        for (i, t) in self.terminal.iter().enumerate() {
            ef[(i, t.state)] = 1.0;
        }
        ef
    }

    /// `eF`.
    pub fn ef_rhs(&self) -> DVector<f64> {
        DVector::from_iterator(self.terminal.len(), self.terminal.iter().map(|t| t.value))
    }

    /// The variables whose hard boxes have a run-time side: each with the
    /// right-hand sides of its hard lower rows (`-v <= rhs`) and upper rows
    /// (`v <= rhs`), the rules of a solve's parameter check.
    pub fn hard_boxes_with_runtime_sides(&self) -> Vec<(Var, Vec<Value>, Vec<Value>)> {
        let mut out: Vec<(Var, Vec<Value>, Vec<Value>)> = Vec::new();
        for r in self.rows.iter().filter(|r| r.soft.is_none()) {
            let [(var, Value::Fixed(c))] = r.terms.as_slice() else {
                continue;
            };
            let i = match out.iter().position(|e| e.0 == *var) {
                Some(i) => i,
                None => {
                    out.push((*var, Vec::new(), Vec::new()));
                    out.len() - 1
                }
            };
            if *c == 1.0 {
                out[i].2.push(r.rhs);
            } else if *c == -1.0 {
                out[i].1.push(r.rhs);
            }
        }
        out.retain(|(_, l, u)| l.iter().chain(u).any(|v| matches!(v, Value::Bound { .. })));
        out
    }

    /// Soft boxes with both sides at run time: their (lower, upper) slots.
    pub fn soft_runtime_bound_pairs(&self) -> Vec<(usize, usize)> {
        let soft_slot = |slot: usize| {
            self.rows.iter().any(|r| {
                r.soft.is_some() && matches!(r.rhs, Value::Bound { slot: s, .. } if s == slot)
            })
        };
        let slots = &self.bound_slots;
        (0..slots.len().saturating_sub(1))
            .filter(|&i| {
                !slots[i].upper
                    && slots[i + 1].upper
                    && slots[i].var == slots[i + 1].var
                    && soft_slot(i)
                    && soft_slot(i + 1)
            })
            .map(|i| (i, i + 1))
            .collect()
    }

    /// Index of a variable within stage `k`'s block.
    pub fn local_index(&self, k: usize, var: Var) -> Option<usize> {
        match var {
            Var::State(i) if k >= 1 => Some(i),
            Var::Input(j) if k < self.horizon => Some(if k >= 1 { self.nx() + j } else { j }),
            _ => None,
        }
    }
}
