//! The Fast MPC solve written once, over symbols: tracing it yields the
//! [`Program`]. Follows the algorithm pinned in `crate::reference` exactly
//! (same start, same residuals, same Newton step, same line search), in the
//! same order of operations as `reference/newton.rs`: folding uses exact
//! identities only, so the two agree bit for bit. Reordering a sum here
//! needs the same change there (the multipliers inherit Y's conditioning).
//!
//! Per Newton iteration (ALGORITHM.md section 2):
//! 1. `prepare`, per stage: row slacks, residuals, Phi_k and its `L D L'`
//!    factor, the stage's pieces of `Y = C Phi^-1 C'` and of `C Phi^-1 rt_d`;
//! 2. `factor_y`, forward over the dynamics blocks: block `L D L'` of `Y`
//!    with the terminal rows last (paper appendix A), and the forward solve;
//! 3. `solve_y`, backward: `dnu`;
//! 4. `step`, per stage: `dz`, `ds`, row slack directions, the longest step;
//! 5. the bounded line search, then the update.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;

use super::ir::*;
use super::linalg::{self, SymMat, packed, packed_strict};
use super::trace::{CondKind, Knowledge, Stage, Sym, Tracer};
use crate::reference::{FRACTION_TO_BOUNDARY, PULL_INSIDE, SLACK_MARGIN};
use crate::spec::model::rows_of;
use crate::spec::problem::{Problem, Softness, Value, Var};

/// Options of the description.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Options {
    /// Unroll the horizon too: every stage gets its own straight-line code.
    pub unroll_horizon: bool,
}

/// Describe the solver for `problem`.
///
/// Fails when a pivot of the Newton system is structurally zero: a variable
/// with no cost and no constraint row makes Phi singular.
pub fn describe(problem: &Problem, options: Options) -> Result<Program, Singular> {
    let mut known: Knowledge = Knowledge::new();
    loop {
        let (program, written, singular) = trace_once(problem, options, known.clone());
        if written == known {
            if let Some(s) = singular.into_iter().next() {
                return Err(s);
            }
            let mut program = program;
            super::prune::prune(&mut program);
            return Ok(program);
        }
        known = written;
    }
}

/// A structurally singular Newton system.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Singular {
    /// The variable whose pivot is zero.
    pub variable: String,
    pub stage: usize,
}

impl std::fmt::Display for Singular {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` at stage {} has no cost and no constraint row, so the Newton system (Phi) is singular; expected a positive weight on it in `cost.q`/`cost.qf`, or a box on it",
            self.variable, self.stage
        )
    }
}

/// One row of a stage, resolved to uniform columns.
#[derive(Debug, Clone)]
struct Row {
    terms: Vec<(usize, Value)>,
    rhs: Value,
    soft: Option<(Softness, usize)>,
}

struct Arrays {
    x: ArrayId,
    du: ArrayId,
    nu: ArrayId,
    nuf: Option<ArrayId>,
    s: Option<ArrayId>,
    dx: ArrayId,
    ddu: ArrayId,
    dnu: ArrayId,
    dnuf: Option<ArrayId>,
    ds: Option<ArrayId>,
    t_row: Option<ArrayId>,
    dt_row: Option<ArrayId>,
    h_row: Option<ArrayId>,
    hss: Option<ArrayId>,
    inv_t: Option<ArrayId>,
    inv_s: Option<ArrayId>,
    rs: Option<ArrayId>,
    rlin: ArrayId,
    rd: ArrayId,
    t_try: Option<ArrayId>,
    rlin_try: ArrayId,
    dlin: ArrayId,
    rtd: ArrayId,
    phi_l: ArrayId,
    phi_invd: ArrayId,
    rp: ArrayId,
    rpf: Option<ArrayId>,
    yee: ArrayId,
    ydd: ArrayId,
    yde: ArrayId,
    ev: ArrayId,
    dv: ArrayId,
    ydf: Option<ArrayId>,
    yff: Option<ArrayId>,
    fv: Option<ArrayId>,
    yl: ArrayId,
    yinvd: ArrayId,
    g: ArrayId,
    yhat: ArrayId,
    gf: Option<ArrayId>,
    ylf: Option<ArrayId>,
    yinvdf: Option<ArrayId>,
    yhatf: Option<ArrayId>,
    lin: ArrayId,
}

struct Scalars {
    warm: ScalarId,
    left: ScalarId,
    res2: ScalarId,
    rp2: ScalarId,
    gamma: ScalarId,
    step: ScalarId,
    ok: ScalarId,
    n2: ScalarId,
    fin: ScalarId,
    primal: ScalarId,
    dual: ScalarId,
    start: ScalarId,
    capped: ScalarId,
    finite: ScalarId,
    iterations: ScalarId,
}

struct Params {
    x0: ParamId,
    w: ParamId,
    target: ParamId,
    bounds: Vec<ParamId>,
    poly_a: Vec<ParamId>,
    poly_b: Vec<ParamId>,
}

struct Desc<'p> {
    p: &'p Problem,
    t: Tracer,
    a: Arrays,
    s: Scalars,
    par: Params,
    nx: usize,
    nu: usize,
    nf: usize,
    horizon: usize,
    options: Options,
    /// Rows of each stage 0..=T.
    rows: Vec<Vec<Row>>,
    /// Structurally zero pivots found.
    singular: Vec<Singular>,
}

fn trace_once(
    problem: &Problem,
    options: Options,
    known: Knowledge,
) -> (Program, Knowledge, Vec<Singular>) {
    let mut t = Tracer::new(known);
    let (nx, nu, nf, th) = (
        problem.nx(),
        problem.nu(),
        problem.terminal.len(),
        problem.horizon,
    );
    let n = nx + nu;
    let rows: Vec<Vec<Row>> = (0..=th)
        .map(|k| {
            let mut soft_i = 0;
            problem
                .stage_rows(k)
                .into_iter()
                .map(|r| {
                    let soft = r.soft.map(|s| {
                        soft_i += 1;
                        (s, soft_i - 1)
                    });
                    Row {
                        terms: r
                            .terms
                            .iter()
                            .map(|&(v, val)| {
                                let col = match v {
                                    Var::State(i) => i,
                                    Var::Input(j) => nx + j,
                                };
                                (col, val)
                            })
                            .collect(),
                        rhs: r.rhs,
                        soft,
                    }
                })
                .collect()
        })
        .collect();
    let max_rows = rows.iter().map(|r| r.len()).max().unwrap_or(0);
    let max_soft = rows
        .iter()
        .map(|r| r.iter().filter(|x| x.soft.is_some()).count())
        .max()
        .unwrap_or(0);
    let stages = th + 1;
    let opt = |t: &mut Tracer, cond: bool, name: &str, doc: &str, st: usize, w: usize| {
        cond.then(|| t.array(name, doc, st, w))
    };
    let opt_scratch = |t: &mut Tracer, cond: bool, name: &str, doc: &str, st: usize, w: usize| {
        cond.then(|| t.scratch_array(name, doc, st, w))
    };
    let a = Arrays {
        x: t.array(
            "x",
            "predicted states x(k), k = 0..=T (x(0) = x0)",
            stages,
            nx,
        ),
        du: t.array("du", "decisions du(k), k = 0..T", stages, nu),
        nu: t.array(
            "nu",
            "multipliers of the dynamics rows, one block per step",
            th,
            nx,
        ),
        nuf: opt(
            &mut t,
            nf > 0,
            "nu_terminal",
            "multipliers of the terminal equalities",
            1,
            nf,
        ),
        s: opt(
            &mut t,
            max_soft > 0,
            "slack",
            "slacks of the soft rows, per stage",
            stages,
            max_soft,
        ),
        dx: t.scratch_array("dx", "Newton direction of x", stages, nx),
        ddu: t.scratch_array("ddu", "Newton direction of du", stages, nu),
        dnu: t.scratch_array("dnu", "Newton direction of nu", th, nx),
        dnuf: opt_scratch(
            &mut t,
            nf > 0,
            "dnu_terminal",
            "Newton direction of the terminal multipliers",
            1,
            nf,
        ),
        ds: opt_scratch(
            &mut t,
            max_soft > 0,
            "dslack",
            "Newton direction of the slacks",
            stages,
            max_soft,
        ),
        t_row: opt_scratch(
            &mut t,
            max_rows > 0,
            "row_slack",
            "t_i = f_i (+ s_i) - a_i' z of every row",
            stages,
            max_rows,
        ),
        dt_row: opt_scratch(
            &mut t,
            max_rows > 0,
            "drow_slack",
            "direction of t_i along the Newton step",
            stages,
            max_rows,
        ),
        h_row: opt_scratch(
            &mut t,
            max_soft > 0,
            "row_curvature",
            "h_i = kappa / t_i^2 of the soft rows",
            stages,
            max_soft,
        ),
        hss: opt_scratch(
            &mut t,
            max_soft > 0,
            "slack_inv_curvature",
            "1 / H_ss,i, H_ss,i = 2 rho2 + h_i + kappa / s_i^2",
            stages,
            max_soft,
        ),
        inv_t: opt_scratch(
            &mut t,
            max_rows > 0,
            "row_inv_slack",
            "1 / t_i",
            stages,
            max_rows,
        ),
        inv_s: opt_scratch(
            &mut t,
            max_soft > 0,
            "inv_slack",
            "1 / s_i",
            stages,
            max_soft,
        ),
        rs: opt_scratch(
            &mut t,
            max_soft > 0,
            "slack_residual",
            "r_s,i = rho1 + 2 rho2 s_i - kappa / t_i - kappa / s_i",
            stages,
            max_soft,
        ),
        rd: t.scratch_array(
            "dual_residual",
            "r_d = 2Hz + g + kappa sum a_i / t_i + C'nu at the current point",
            stages,
            n,
        ),
        t_try: opt_scratch(
            &mut t,
            max_rows > 0,
            "row_slack_trial",
            "t_i at the line search's trial point",
            stages,
            max_rows,
        ),
        rlin_try: t.scratch_array(
            "dual_linear_trial",
            "2Hz + g + C'nu at the trial point",
            stages,
            n,
        ),
        rlin: t.scratch_array(
            "dual_linear",
            "2Hz + g + C'nu (the dual residual without the barrier)",
            stages,
            n,
        ),
        dlin: t.scratch_array(
            "ddual_linear",
            "2H dz + C'dnu (its change along the step)",
            stages,
            n,
        ),
        rtd: t.scratch_array(
            "dual_reduced",
            "reduced dual residual rt_d (soft slacks eliminated)",
            stages,
            n,
        ),
        phi_l: t.scratch_array(
            "phi_l",
            "unit lower factor of Phi_k = L D L', packed strict lower",
            stages,
            n * n.saturating_sub(1) / 2,
        ),
        phi_invd: t.scratch_array("phi_inv_d", "1 / D of Phi_k = L D L'", stages, n),
        rp: t.scratch_array(
            "primal_residual",
            "r_p of the dynamics rows, one block per step",
            th,
            nx,
        ),
        rpf: opt_scratch(
            &mut t,
            nf > 0,
            "primal_residual_terminal",
            "r_p of the terminal rows",
            1,
            nf,
        ),
        yee: t.scratch_array(
            "y_ee",
            "E_k Phi_k^-1 E_k' (packed lower)",
            stages,
            nx * (nx + 1) / 2,
        ),
        ydd: t.scratch_array(
            "y_dd",
            "D_k Phi_k^-1 D_k' (packed lower)",
            stages,
            nx * (nx + 1) / 2,
        ),
        yde: t.scratch_array("y_de", "D_k Phi_k^-1 E_k' = Y(k-1, k)", stages, nx * nx),
        ev: t.scratch_array("e_v", "E_k Phi_k^-1 rt_d", stages, nx),
        dv: t.scratch_array("d_v", "D_k Phi_k^-1 rt_d", stages, nx),
        ydf: opt_scratch(
            &mut t,
            nf > 0,
            "y_df",
            "D_T Phi_T^-1 EF' = Y(T-1, F)",
            1,
            nx * nf,
        ),
        yff: opt_scratch(
            &mut t,
            nf > 0,
            "y_ff",
            "EF Phi_T^-1 EF' = Y(F, F) (packed lower)",
            1,
            nf * (nf + 1) / 2,
        ),
        fv: opt_scratch(&mut t, nf > 0, "f_v", "EF Phi_T^-1 rt_d", 1, nf),
        yl: t.scratch_array(
            "y_l",
            "unit lower factor of each diagonal block of Y, packed strict lower",
            th,
            nx * nx.saturating_sub(1) / 2,
        ),
        yinvd: t.scratch_array("y_inv_d", "1 / D of each diagonal block of Y", th, nx),
        g: t.scratch_array(
            "y_g",
            "G_j' = L_(j-1)^-1 Y(j-1, j): the off-diagonal blocks of the factor",
            th,
            nx * nx,
        ),
        yhat: t.scratch_array("y_hat", "D^-1 L^-1 beta, block by block", th, nx),
        gf: opt_scratch(
            &mut t,
            nf > 0,
            "y_g_terminal",
            "G_F' = L_(T-1)^-1 Y(T-1, F)",
            1,
            nx * nf,
        ),
        ylf: opt_scratch(
            &mut t,
            nf > 0,
            "y_l_terminal",
            "unit lower factor of the terminal block",
            1,
            nf * nf.saturating_sub(1) / 2,
        ),
        yinvdf: opt_scratch(
            &mut t,
            nf > 0,
            "y_inv_d_terminal",
            "1 / D of the terminal block",
            1,
            nf,
        ),
        yhatf: opt_scratch(
            &mut t,
            nf > 0,
            "y_hat_terminal",
            "D^-1 L^-1 beta of the terminal block",
            1,
            nf,
        ),
        lin: t.array(
            "linear_cost",
            "g of the tracking cost: -2 Q xS and -2 Qf xS (eq. 11)",
            2,
            nx,
        ),
    };
    let s = Scalars {
        warm: t.scalar(
            "warm",
            "1 when the workspace holds a solution to warm-start from",
        ),
        left: t.scalar(
            "backtracks_left",
            "shrinks the decrease phase may still make",
        ),
        res2: t.scalar("residual2", "||r||^2 at the current point"),
        rp2: t.scalar("primal2", "||r_p||^2 at the current point"),
        gamma: t.scalar(
            "gamma",
            "max_i -dt_i / t_i: the step is feasible iff step * gamma < 1",
        ),
        step: t.scalar("step", "line search step"),
        ok: t.scalar("accepted", "1 when the line search phase found its step"),
        n2: t.scalar("trial2", "||r||^2 at the trial step"),
        fin: t.scalar(
            "finite_sum",
            "sum of 0 * v over the solution: 0 iff all finite",
        ),
        primal: t.scalar("status_primal", "||r_p|| at the returned point"),
        dual: t.scalar("status_dual", "||(r_d, r_s)|| at the returned point"),
        start: t.scalar("status_start", "||r|| at the starting point"),
        capped: t.scalar("status_capped", "1 when a line search hit its cap"),
        finite: t.scalar("status_finite", "1 when the solution is finite"),
        iterations: t.scalar("status_iterations", "Newton iterations done"),
    };
    let x0 = t.param(
        ParamKind::X0,
        "x0",
        "current state x(0)",
        ParamShape::Vector(nx),
    );
    let w = t.param(
        ParamKind::Disturbance,
        "w",
        "disturbance estimate w added to every predicted step",
        ParamShape::Vector(nx),
    );
    let target = t.param(
        ParamKind::Target,
        "target",
        "target state xS of the tracking cost (eq. 10, 11)",
        ParamShape::Vector(nx),
    );
    let mut bounds = Vec::new();
    for (index, slot) in problem.bound_slots.iter().enumerate() {
        let name = format!(
            "{}_{}",
            if slot.upper { "upper" } else { "lower" },
            var_name(problem, slot.var)
        );
        bounds.push(t.param(
            ParamKind::Bound {
                slot: index,
                upper: slot.upper,
            },
            &name,
            &format!("run-time {}", slot.label),
            ParamShape::Scalar,
        ));
    }
    let mut poly_a = Vec::new();
    let mut poly_b = Vec::new();
    for (g, grp) in problem.polytopes.iter().enumerate() {
        let on: Vec<String> = grp
            .states
            .iter()
            .map(|&i| problem.state_names[i].clone())
            .collect();
        poly_a.push(t.param(
            ParamKind::PolytopeCoefficients { group: g },
            &format!("polytope{g}_a"),
            &format!(
                "per stage k = 1..=T (index k-1): {} rows of coefficients on ({})",
                grp.rows,
                on.join(", ")
            ),
            ParamShape::Staged {
                stages: th,
                dims: vec![grp.rows, grp.states.len()],
            },
        ));
        poly_b.push(t.param(
            ParamKind::PolytopeOffsets { group: g },
            &format!("polytope{g}_b"),
            &format!(
                "per stage k = 1..=T (index k-1): offsets b_i of a_i' ({}) <= b_i",
                on.join(", ")
            ),
            ParamShape::Staged {
                stages: th,
                dims: vec![grp.rows],
            },
        ));
    }
    let par = Params {
        x0,
        w,
        target,
        bounds,
        poly_a,
        poly_b,
    };
    let mut d = Desc {
        p: problem,
        t,
        a,
        s,
        par,
        nx,
        nu,
        nf,
        horizon: th,
        options,
        rows,
        singular: Vec::new(),
    };
    let program = d.build();
    let written = std::mem::take(&mut d.t.written);
    (program, written, d.singular)
}

fn var_name(problem: &Problem, v: Var) -> String {
    match v {
        Var::State(i) => problem.state_names[i].clone(),
        Var::Input(j) => problem.input_names[j].clone(),
    }
}

fn mat(m: &DMatrix<f64>) -> SymMat {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| Sym::C(m[(i, j)])).collect())
        .collect()
}

impl Desc<'_> {
    /// Stage class: rows and live variables are the same within a class.
    fn class(&self, k: usize) -> usize {
        if self.options.unroll_horizon {
            k
        } else if k == 0 {
            0
        } else if k < self.horizon {
            1
        } else {
            2
        }
    }

    /// Runs of consecutive stages in `range` with the same signature.
    fn groups(
        &self,
        range: std::ops::Range<usize>,
        sig: impl Fn(usize) -> Vec<usize>,
    ) -> Vec<(usize, usize)> {
        let mut out: Vec<(usize, usize)> = Vec::new();
        for k in range {
            match out.last_mut() {
                Some((_, end)) if *end == k && sig(k - 1) == sig(k) => *end = k + 1,
                _ => out.push((k, k + 1)),
            }
        }
        out
    }

    /// Trace `f` for every stage of `range`, one loop per group.
    fn per_stage(
        &mut self,
        what: &str,
        range: std::ops::Range<usize>,
        sig: impl Fn(&Self, usize) -> Vec<usize>,
        reverse: bool,
        f: &mut dyn FnMut(&mut Self, Stage),
    ) {
        let mut groups = self.groups(range, |k| sig(self, k));
        if reverse {
            groups.reverse();
        }
        for (a, b) in groups {
            let comment = if b - a == 1 {
                format!("{what}: stage {a}")
            } else {
                format!("{what}: stages {a}..{b}")
            };
            // The tracer's closure gets the tracer; `f` needs all of `self`:
            // lend the tracer back into `self` around each call.
            let mut t = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
            t.for_stages(comment, a, b, reverse, |tt, st| {
                std::mem::swap(tt, &mut self.t);
                f(self, st);
                std::mem::swap(tt, &mut self.t);
            });
            self.t = t;
        }
    }

    fn stage_sig(&self, k: usize) -> Vec<usize> {
        vec![self.class(k)]
    }

    fn pair_sig(&self, k: usize) -> Vec<usize> {
        vec![self.class(k), self.class(k + 1)]
    }

    fn live(&self, k: usize) -> Vec<usize> {
        let mut v = Vec::new();
        if k >= 1 {
            v.extend(0..self.nx);
        }
        if k < self.horizon {
            v.extend(self.nx..self.nx + self.nu);
        }
        v
    }

    fn value(&mut self, v: Value, st: Stage) -> Sym {
        match v {
            Value::Fixed(c) => Sym::C(c),
            Value::Bound { slot, negate } => {
                let b = self.t.load_param(self.par.bounds[slot], None, 0);
                if negate { self.t.neg(b) } else { b }
            }
            Value::Polytope { group, row, col } => {
                let dims = self.p.polytopes[group].states.len();
                match col {
                    Some(c) => {
                        self.t
                            .load_param(self.par.poly_a[group], Some(st.at(-1)), row * dims + c)
                    }
                    None => self
                        .t
                        .load_param(self.par.poly_b[group], Some(st.at(-1)), row),
                }
            }
        }
    }

    /// z_k in uniform columns (x then du); columns not of this stage are 0.
    fn load_z(&mut self, st: Stage, k: usize, x: ArrayId, du: ArrayId) -> Vec<Sym> {
        let mut z = vec![Sym::ZERO; self.nx + self.nu];
        for c in self.live(k) {
            z[c] = if c < self.nx {
                self.t.load(x, st.here(), c)
            } else {
                self.t.load(du, st.here(), c - self.nx)
            };
        }
        z
    }

    fn store_z(&mut self, st: Stage, k: usize, x: ArrayId, du: ArrayId, z: &[Sym]) {
        for c in self.live(k) {
            if c < self.nx {
                self.t.store(x, st.here(), c, z[c]);
            } else {
                self.t.store(du, st.here(), c - self.nx, z[c]);
            }
        }
    }

    /// Row coefficients (uniform columns) and right-hand side.
    fn row_numbers(&mut self, row: &Row, st: Stage) -> (Vec<(usize, Sym)>, Sym) {
        let terms = row
            .terms
            .iter()
            .map(|&(c, v)| (c, self.value(v, st)))
            .collect();
        let rhs = self.value(row.rhs, st);
        (terms, rhs)
    }

    fn row_dot(&mut self, terms: &[(usize, Sym)], z: &[Sym]) -> Sym {
        let mut acc = Sym::ZERO;
        for &(c, a) in terms {
            acc = self.t.fma(acc, a, z[c]);
        }
        acc
    }

    fn kappa(&self) -> Sym {
        Sym::C(self.p.settings.kappa)
    }

    fn h_block(&self, k: usize) -> SymMat {
        let n = self.nx + self.nu;
        let mut h = linalg::zeros(n, n);
        let q = if k == self.horizon {
            &self.p.qf
        } else {
            &self.p.q
        };
        if k >= 1 {
            for i in 0..self.nx {
                for j in 0..self.nx {
                    h[i][j] = Sym::C(q[(i, j)]);
                }
            }
        }
        if k < self.horizon {
            for i in 0..self.nu {
                for j in 0..self.nu {
                    h[self.nx + i][self.nx + j] = Sym::C(self.p.r[(i, j)]);
                }
            }
        }
        h
    }

    /// `2 H_k v + g_k` (g only when `with_g`).
    fn two_h(&mut self, k: usize, st: Stage, v: &[Sym], with_g: bool) -> Vec<Sym> {
        let h = self.h_block(k);
        let n = self.nx + self.nu;
        let mut out = vec![Sym::ZERO; n];
        for c in self.live(k) {
            let mut acc = Sym::ZERO;
            for j in self.live(k) {
                let two = self.t.mul(Sym::C(2.0), h[c][j]);
                acc = self.t.fma(acc, two, v[j]);
            }
            if with_g && self.p.tracking && c < self.nx {
                let which = if k == self.horizon { 1 } else { 0 };
                let g = self.t.load(self.a.lin, StageIndex::Fixed(which), c);
                acc = self.t.add(acc, g);
            }
            out[c] = acc;
        }
        let _ = st;
        out
    }

    /// `(C' m)_k` for multipliers `m` (dynamics blocks `mu`, terminal `mf`).
    fn c_transpose(&mut self, k: usize, st: Stage, mu: ArrayId, mf: Option<ArrayId>) -> Vec<Sym> {
        let (nx, nu, th) = (self.nx, self.nu, self.horizon);
        let mut out = vec![Sym::ZERO; nx + nu];
        let a = mat(&self.p.model.a);
        let b = mat(&self.p.model.b);
        if k >= 1 {
            for (i, o) in out.iter_mut().enumerate().take(nx) {
                *o = self.t.load(mu, st.at(-1), i);
            }
        }
        if k < th {
            let m: Vec<Sym> = (0..nx).map(|i| self.t.load(mu, st.here(), i)).collect();
            if k >= 1 {
                for j in 0..nx {
                    let col: Vec<Sym> = (0..nx).map(|i| a[i][j]).collect();
                    let v = self.t.dot(&col, &m);
                    out[j] = self.t.sub(out[j], v);
                }
            }
            for j in 0..nu {
                let col: Vec<Sym> = (0..nx).map(|i| b[i][j]).collect();
                let v = self.t.dot(&col, &m);
                out[nx + j] = self.t.sub(out[nx + j], v);
            }
        }
        if k == th
            && let Some(mf) = mf
        {
            for (r, term) in self.p.terminal.clone().iter().enumerate() {
                let m = self.t.load(mf, StageIndex::Fixed(0), r);
                out[term.state] = self.t.add(out[term.state], m);
            }
        }
        out
    }

    // ---- the functions -----------------------------------------------------------

    fn build(&mut self) -> Program {
        let start = self.start_fn();
        let iterate = self.iterate_fn();
        let finish = self.finish_fn();
        let mut functions = vec![start, iterate, finish];
        let (fs, fi, ff) = (FunctionId(0), FunctionId(1), FunctionId(2));
        // solve = start, the Newton iterations, finish
        self.t.call(fs);
        let max = crate::spec::problem::MAX_ITERATIONS;
        self.t.repeat(Count::Iterations { max }, |t| t.call(fi));
        self.t.call(ff);
        functions.push(Function {
            name: "solve".into(),
            doc: "One MPC step: start (warm or cold), the Newton iterations, the status.".into(),
            body: self.t.take_body(),
            public: true,
        });
        let p = self.p;
        let target = rows_of(&crate::instance::target::target_matrix(p));
        Program {
            name: p.name.clone(),
            nx: self.nx,
            nu: self.nu,
            ny: p.ny(),
            horizon: self.horizon,
            n_terminal: self.nf,
            iterations: p.settings.iterations,
            max_iterations: max,
            kappa: p.settings.kappa,
            gap_bound: p.settings.kappa * p.barrier_terms() as f64,
            arrays: self.t.arrays.clone(),
            scalars: self.t.scalars.clone(),
            params: self.t.params.clone(),
            functions,
            consts: vec![
                ConstMatrix {
                    name: "A".into(),
                    doc: "discrete A of x(k+1) = A x(k) + B du(k) + w".into(),
                    rows: rows_of(&p.model.a),
                },
                ConstMatrix {
                    name: "B".into(),
                    doc: "discrete B".into(),
                    rows: rows_of(&p.model.b),
                },
                ConstMatrix {
                    name: "C".into(),
                    doc: "output matrix: r(k) = C x(k)".into(),
                    rows: rows_of(&p.model.c),
                },
                ConstMatrix {
                    name: "TARGET_MATRIX".into(),
                    doc: "least-squares solution matrix of eq. 10: xS = M (w, rS)".into(),
                    rows: target,
                },
            ],
            layout: Layout {
                x: self.a.x,
                du: self.a.du,
                nu: self.a.nu,
                nu_terminal: self.a.nuf,
                slack: self.a.s,
                soft_rows: self
                    .rows
                    .iter()
                    .map(|r| r.iter().filter(|x| x.soft.is_some()).count())
                    .collect(),
                solve: FunctionId(3),
                start: fs,
                iterate: fi,
                finish: ff,
                warm: self.s.warm,
                status_primal: self.s.primal,
                status_dual: self.s.dual,
                status_start: self.s.start,
                status_capped: self.s.capped,
                status_finite: self.s.finite,
                status_iterations: self.s.iterations,
            },
        }
    }

    fn start_fn(&mut self) -> Function {
        let (nx, nu, th) = (self.nx, self.nu, self.horizon);
        let (ax, adu, anu) = (self.a.x, self.a.du, self.a.nu);
        let x0 = self.par.x0;
        let w = self.par.w;
        self.t.block("x(0) = x0", |t| {
            for i in 0..nx {
                let v = t.load_param(x0, None, i);
                t.store(ax, StageIndex::Fixed(0), i, v);
            }
        });
        if self.p.tracking {
            let (q, qf, lin, target) =
                (mat(&self.p.q), mat(&self.p.qf), self.a.lin, self.par.target);
            self.t
                .block("linear cost of tracking (eq. 11): -2 Q xS, -2 Qf xS", |t| {
                    let xs: Vec<Sym> = (0..nx).map(|i| t.load_param(target, None, i)).collect();
                    for (which, m) in [(0, &q), (1, &qf)] {
                        let v = linalg::mat_vec(t, m, &xs);
                        for (i, vi) in v.into_iter().enumerate() {
                            let g = t.mul(Sym::C(-2.0), vi);
                            t.store(lin, StageIndex::Fixed(which), i, g);
                        }
                    }
                });
        }
        let a = mat(&self.p.model.a);
        let nuf = self.a.nuf;
        let warm_start = self.p.settings.warm_start;
        let warm = self.s.warm;
        let nf = self.nf;
        // The warm branch and the cold branch, traced into an if/else.
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        let cold = |t: &mut Tracer| {
            t.comment("cold start: du = 0, x(k+1) = A x(k) + w, nu = 0");
            t.for_stages("du(k) = 0", 0, th, false, |t, st| {
                for j in 0..nu {
                    t.store(adu, st.here(), j, Sym::ZERO);
                }
            });
            t.for_stages("x(k+1) = A x(k) + w", 0, th, false, |t, st| {
                let xk: Vec<Sym> = (0..nx).map(|i| t.load(ax, st.here(), i)).collect();
                let ax_k = linalg::mat_vec(t, &a, &xk);
                for (i, v) in ax_k.into_iter().enumerate() {
                    let wi = t.load_param(w, None, i);
                    let s = t.add(v, wi);
                    t.store(ax, st.at(1), i, s);
                }
            });
            t.for_stages("nu = 0", 0, th, false, |t, st| {
                for i in 0..nx {
                    t.store(anu, st.here(), i, Sym::ZERO);
                }
            });
            if let Some(nuf) = nuf {
                for r in 0..nf {
                    t.store(nuf, StageIndex::Fixed(0), r, Sym::ZERO);
                }
            }
        };
        if warm_start {
            me.if_then(
                |t| (t.load_scalar(warm), CondKind::Gt, Sym::C(0.5)),
                |t| {
                    t.comment("warm start: shift the previous solution by one stage");
                    let xt: Vec<Sym> = (0..nx)
                        .map(|i| t.load(ax, StageIndex::Fixed(th), i))
                        .collect();
                    let axt = linalg::mat_vec(t, &a, &xt);
                    let new_xt: Vec<Sym> = axt
                        .into_iter()
                        .enumerate()
                        .map(|(i, v)| {
                            let wi = t.load_param(w, None, i);
                            t.add(v, wi)
                        })
                        .collect();
                    t.for_stages("du(k) = du(k+1)", 0, th - 1, false, |t, st| {
                        for j in 0..nu {
                            let v = t.load(adu, st.at(1), j);
                            t.store(adu, st.here(), j, v);
                        }
                    });
                    t.block("du(T-1) = 0", |t| {
                        for j in 0..nu {
                            t.store(adu, StageIndex::Fixed(th - 1), j, Sym::ZERO);
                        }
                    });
                    t.for_stages("x(k) = x(k+1)", 1, th, false, |t, st| {
                        for i in 0..nx {
                            let v = t.load(ax, st.at(1), i);
                            t.store(ax, st.here(), i, v);
                        }
                    });
                    t.block("x(T) = A x(T) + w", |t| {
                        for (i, v) in new_xt.iter().enumerate() {
                            t.store(ax, StageIndex::Fixed(th), i, *v);
                        }
                    });
                    t.for_stages(
                        "nu(k) = nu(k+1), the last block kept",
                        0,
                        th - 1,
                        false,
                        |t, st| {
                            for i in 0..nx {
                                let v = t.load(anu, st.at(1), i);
                                t.store(anu, st.here(), i, v);
                            }
                        },
                    );
                },
                cold,
            );
        } else {
            cold(&mut me);
        }
        self.t = me;
        if warm_start {
            self.t.set_scalar(warm, Sym::ONE);
        }
        // Pull the start strictly inside the hard boxes.
        self.per_stage(
            "pull inside the hard boxes",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.pull_inside(st),
        );
        // Slacks of the soft rows.
        if self.a.s.is_some() {
            self.per_stage(
                "slacks: s_i = max(a_i' z - f_i, 0) + margin",
                0..th + 1,
                Self::stage_sig,
                false,
                &mut |d, st| d.init_slacks(st),
            );
        }
        self.t.set_scalar(self.s.capped, Sym::ZERO);
        self.t.set_scalar(self.s.iterations, Sym::ZERO);
        self.t.set_scalar(self.s.res2, Sym::ZERO);
        self.t.set_scalar(self.s.rp2, Sym::ZERO);
        self.per_stage(
            "the residual at the starting point",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.point_residual(st, false),
        );
        let (res2, start) = (self.s.res2, self.s.start);
        self.t.block("status: residual norm at the start", |t| {
            let r = t.load_scalar(res2);
            let n = t.sqrt(r);
            t.set_scalar(start, n);
        });
        Function {
            name: "start".into(),
            doc: "Start of a solve: x(0) = x0, the tracking cost, the warm start (shifted previous solution) or a cold start, pulled inside the hard boxes, and the soft-row slacks (as fastmpc_codegen::reference::ReferenceSolver::start).".into(),
            body: self.t.take_body(),
            public: true,
        }
    }

    fn pull_inside(&mut self, st: Stage) {
        let k = st.representative();
        let rows = self.rows[k].clone();
        let mut z = self.load_z(st, k, self.a.x, self.a.du);
        for c in self.live(k) {
            let mut lowers = Vec::new();
            let mut uppers = Vec::new();
            for r in rows
                .iter()
                .filter(|r| r.soft.is_none() && r.terms.len() == 1 && r.terms[0].0 == c)
            {
                match r.terms[0].1 {
                    Value::Fixed(1.0) => uppers.push(self.value(r.rhs, st)),
                    Value::Fixed(-1.0) => {
                        let f = self.value(r.rhs, st);
                        lowers.push(self.t.neg(f));
                    }
                    _ => {}
                }
            }
            if lowers.is_empty() && uppers.is_empty() {
                continue;
            }
            let pick = |t: &mut Tracer, v: &[Sym], upper: bool| {
                let mut acc: Option<Sym> = None;
                for &b in v {
                    acc = Some(match acc {
                        None => b,
                        Some(a) if upper => t.min(a, b),
                        Some(a) => t.max(a, b),
                    });
                }
                acc
            };
            let l = pick(&mut self.t, &lowers, false);
            let u = pick(&mut self.t, &uppers, true);
            let frac = Sym::C(PULL_INSIDE);
            let one_sided_margin = |t: &mut Tracer, b: Sym| {
                let nb = t.neg(b);
                let ab = t.max(b, nb);
                let m = t.max(Sym::ONE, ab);
                t.mul(frac, m)
            };
            let v = z[c];
            let clipped = match (l, u) {
                (Some(l), Some(u)) => {
                    let width = self.t.sub(u, l);
                    let m = self.t.mul(frac, width);
                    let lo = self.t.add(l, m);
                    let hi = self.t.sub(u, m);
                    let a = self.t.max(v, lo);
                    let clipped = self.t.min(a, hi);
                    // nothing when the box has no interior
                    match width {
                        Sym::C(wd) if wd > 0.0 => clipped,
                        Sym::C(_) => v,
                        Sym::T(_) => {
                            self.store_col(st, c, clipped, Some(width));
                            continue;
                        }
                    }
                }
                (Some(l), None) => {
                    let m = one_sided_margin(&mut self.t, l);
                    let lo = self.t.add(l, m);
                    self.t.max(v, lo)
                }
                (None, Some(u)) => {
                    let m = one_sided_margin(&mut self.t, u);
                    let hi = self.t.sub(u, m);
                    self.t.min(v, hi)
                }
                (None, None) => continue,
            };
            z[c] = clipped;
            self.store_col(st, c, clipped, None);
        }
    }

    /// Store one z column, only when `width > 0` if given.
    fn store_col(&mut self, st: Stage, c: usize, v: Sym, width: Option<Sym>) {
        let (ax, adu, nx) = (self.a.x, self.a.du, self.nx);
        let store = move |t: &mut Tracer| {
            if c < nx {
                t.store(ax, st.here(), c, v)
            } else {
                t.store(adu, st.here(), c - nx, v)
            }
        };
        match width {
            None => store(&mut self.t),
            Some(wd) => self
                .t
                .if_then(|_| (wd, CondKind::Gt, Sym::ZERO), store, |_| {}),
        }
    }

    fn init_slacks(&mut self, st: Stage) {
        let k = st.representative();
        let rows = self.rows[k].clone();
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let s_arr = self.a.s.expect("soft rows have slacks");
        for r in &rows {
            let Some((_, si)) = r.soft else { continue };
            let (terms, f) = self.row_numbers(r, st);
            let az = self.row_dot(&terms, &z);
            let viol = self.t.sub(az, f);
            let pos = self.t.max(viol, Sym::ZERO);
            let s = self.t.add(pos, Sym::C(SLACK_MARGIN));
            self.t.store(s_arr, st.here(), si, s);
        }
    }

    /// Residuals at the current point for stage k; returns (rd, rs, rp) sums of squares,
    /// and stores what `prepare` needs when `for_newton`.
    /// The residual at a point, for stage k (ALGORITHM.md section 2). At the
    /// start of a solve the point is (z, s, nu) itself; in the line search it
    /// is the trial point, where every row slack, the linear part of the dual
    /// residual and the soft slacks are linear in the step
    /// (`t + step dt`, `r_lin + step d_lin`, `s + step ds`). Stores what the
    /// next Newton step needs (1/t, 1/s, r_s, r_d) into the current arrays
    /// (start) or the trial arrays (line search), and adds the squared norm.
    fn point_residual(&mut self, st: Stage, trial: bool) {
        let k = st.representative();
        let (nx, nu, th) = (self.nx, self.nu, self.horizon);
        let n = nx + nu;
        let kappa = self.kappa();
        let rows = self.rows[k].clone();
        let live = self.live(k);
        let a = &self.a;
        // What the trial reads (t, r_lin) must survive a rejected trial;
        // the rest is read only by the next Newton step, so it goes straight
        // to the current arrays (the accepted trial is the last one run).
        let (inv_t_out, inv_s_out, rs_out, rd_out) = (a.inv_t, a.inv_s, a.rs, a.rd);
        let (t_out, rlin_out) = if trial {
            (a.t_try, a.rlin_try)
        } else {
            (a.t_row, a.rlin)
        };
        let step = if trial {
            self.t.load_scalar(self.s.step)
        } else {
            Sym::ZERO
        };
        let z = if trial {
            vec![Sym::ZERO; n]
        } else {
            self.load_z(st, k, self.a.x, self.a.du)
        };
        // linear part of the dual residual: 2Hz + g + C'nu
        let mut rlin = vec![Sym::ZERO; n];
        if trial {
            for &c in &live {
                let r = self.t.load(self.a.rlin, st.here(), c);
                let d = self.t.load(self.a.dlin, st.here(), c);
                rlin[c] = self.t.fma(r, step, d);
            }
        } else {
            let two_hz = self.two_h(k, st, &z, true);
            let ctnu = self.c_transpose(k, st, self.a.nu, self.a.nuf);
            for &c in &live {
                rlin[c] = self.t.add(two_hz[c], ctnu[c]);
            }
        }
        for &c in &live {
            self.t.store(rlin_out, st.here(), c, rlin[c]);
        }
        let mut rd = rlin.clone();
        let mut sq = Sym::ZERO;
        for (i, r) in rows.iter().enumerate() {
            let (terms, f) = self.row_numbers(r, st);
            let (tv, s) = if trial {
                let t0 = self.t.load(self.a.t_row.expect("rows"), st.here(), i);
                let dt = self.t.load(self.a.dt_row.expect("rows"), st.here(), i);
                let s = r.soft.map(|(_, si)| {
                    let s0 = self.t.load(self.a.s.expect("soft"), st.here(), si);
                    let ds = self.t.load(self.a.ds.expect("soft"), st.here(), si);
                    self.t.fma(s0, step, ds)
                });
                (self.t.fma(t0, step, dt), s)
            } else {
                let az = self.row_dot(&terms, &z);
                match r.soft {
                    Some((_, si)) => {
                        let s = self.t.load(self.a.s.expect("slacks"), st.here(), si);
                        let fs = self.t.add(f, s);
                        (self.t.sub(fs, az), Some(s))
                    }
                    None => (self.t.sub(f, az), None),
                }
            };
            self.t.store(t_out.expect("rows"), st.here(), i, tv);
            let inv_t = self.t.div(Sym::ONE, tv);
            self.t.store(inv_t_out.expect("rows"), st.here(), i, inv_t);
            let kinv = self.t.mul(kappa, inv_t);
            for &(c, a) in &terms {
                rd[c] = self.t.fma(rd[c], kinv, a);
            }
            if let (Some((soft, si)), Some(s)) = (r.soft, s) {
                // r_s = rho1 + 2 rho2 s - kappa/t - kappa/s
                let two_rho2_s = self.t.mul(Sym::C(2.0 * soft.rho2), s);
                let a1 = self.t.add(Sym::C(soft.rho1), two_rho2_s);
                let a2 = self.t.sub(a1, kinv);
                let inv_s = self.t.div(Sym::ONE, s);
                let kinv_s = self.t.mul(kappa, inv_s);
                let rs = self.t.sub(a2, kinv_s);
                sq = self.t.fma(sq, rs, rs);
                self.t.store(rs_out.expect("soft"), st.here(), si, rs);
                self.t.store(inv_s_out.expect("soft"), st.here(), si, inv_s);
            }
        }
        for &c in &live {
            sq = self.t.fma(sq, rd[c], rd[c]);
            self.t.store(rd_out, st.here(), c, rd[c]);
        }
        if trial {
            let n2 = self.t.load_scalar(self.s.n2);
            let v = self.t.add(n2, sq);
            self.t.set_scalar(self.s.n2, v);
            return;
        }
        // primal residual of the dynamics block k: x(k+1) - A x(k) - B du(k) - w
        let mut sq_primal = Sym::ZERO;
        if k < th {
            let a = mat(&self.p.model.a);
            let b = mat(&self.p.model.b);
            let xk: Vec<Sym> = (0..nx)
                .map(|i| self.t.load(self.a.x, st.here(), i))
                .collect();
            for i in 0..nx {
                let next = self.t.load(self.a.x, st.at(1), i);
                let axi = self.t.dot(&a[i], &xk);
                let bu = self.t.dot(&b[i], &z[nx..]);
                let wi = self.t.load_param(self.par.w, None, i);
                let r1 = self.t.sub(next, axi);
                let r2 = self.t.sub(r1, bu);
                let r = self.t.sub(r2, wi);
                sq_primal = self.t.fma(sq_primal, r, r);
                self.t.store(self.a.rp, st.here(), i, r);
            }
        } else {
            for (row, term) in self.p.terminal.clone().iter().enumerate() {
                let r = self.t.sub(z[term.state], Sym::C(term.value));
                sq_primal = self.t.fma(sq_primal, r, r);
                self.t
                    .store(self.a.rpf.expect("terminal"), StageIndex::Fixed(0), row, r);
            }
        }
        let res2 = self.t.load_scalar(self.s.res2);
        let rp2 = self.t.load_scalar(self.s.rp2);
        let a1 = self.t.add(res2, sq);
        let a2 = self.t.add(a1, sq_primal);
        self.t.set_scalar(self.s.res2, a2);
        let b1 = self.t.add(rp2, sq_primal);
        self.t.set_scalar(self.s.rp2, b1);
    }

    /// The Newton system's stage pieces at the current point: the soft-row
    /// elimination (section 3), Phi_k = L D L', and Phi_k^-1 applied to the
    /// stage's columns of C' and to rt_d.
    fn prepare_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, th) = (self.nx, self.horizon);
        let kappa = self.kappa();
        let rows = self.rows[k].clone();
        let live = self.live(k);
        let mut rtd: Vec<Sym> = vec![Sym::ZERO; nx + self.nu];
        for &c in &live {
            rtd[c] = self.t.load(self.a.rd, st.here(), c);
        }
        let mut phi_terms: Vec<(Vec<(usize, Sym)>, Sym)> = Vec::new();
        for (i, r) in rows.iter().enumerate() {
            let (terms, _) = self.row_numbers(r, st);
            let inv_t = self.t.load(self.a.inv_t.expect("rows"), st.here(), i);
            let kinv = self.t.mul(kappa, inv_t);
            let h = self.t.mul(kinv, inv_t);
            match r.soft {
                Some((soft, si)) => {
                    // H_ss = 2 rho2 + h + kappa / s^2
                    let inv_s = self.t.load(self.a.inv_s.expect("soft"), st.here(), si);
                    let rs = self.t.load(self.a.rs.expect("soft"), st.here(), si);
                    let kinv_s = self.t.mul(kappa, inv_s);
                    let ks2 = self.t.mul(kinv_s, inv_s);
                    let b1 = self.t.add(Sym::C(2.0 * soft.rho2), h);
                    let hss = self.t.add(b1, ks2);
                    let inv_hss = self.t.div(Sym::ONE, hss);
                    self.t.store(self.a.h_row.expect("soft"), st.here(), si, h);
                    self.t
                        .store(self.a.hss.expect("soft"), st.here(), si, inv_hss);
                    // weight in Phi: h - h^2 / H_ss; rt_d gets (h r_s / H_ss) a
                    let h_over = self.t.mul(h, inv_hss);
                    let hh = self.t.mul(h_over, h);
                    let weight = self.t.sub(h, hh);
                    let corr = self.t.mul(h_over, rs);
                    for &(c, a) in &terms {
                        rtd[c] = self.t.fma(rtd[c], corr, a);
                    }
                    phi_terms.push((terms, weight));
                }
                None => phi_terms.push((terms, h)),
            }
        }
        for &c in &live {
            self.t.store(self.a.rtd, st.here(), c, rtd[c]);
        }
        // Phi_k = 2H + sum w_i a_i a_i' over the live columns
        let live = self.live(k);
        let m = live.len();
        let h = self.h_block(k);
        let mut phi = linalg::zeros(m, m);
        for (ii, &ci) in live.iter().enumerate() {
            for (jj, &cj) in live.iter().enumerate().take(ii + 1) {
                phi[ii][jj] = self.t.mul(Sym::C(2.0), h[ci][cj]);
            }
        }
        for (terms, wgt) in &phi_terms {
            for &(ci, ai) in terms {
                let wa = self.t.mul(*wgt, ai);
                for &(cj, aj) in terms {
                    let (ii, jj) = (pos(&live, ci), pos(&live, cj));
                    if jj <= ii {
                        phi[ii][jj] = self.t.fma(phi[ii][jj], wa, aj);
                    }
                }
            }
        }
        let (l, invd) = linalg::ldl(&mut self.t, &phi);
        for (ii, d) in invd.iter().enumerate() {
            if let Sym::C(c) = d
                && !(c.is_finite() && *c > 0.0)
            {
                let c = live[ii];
                let variable = if c < nx {
                    self.p.state_names[c].clone()
                } else {
                    self.p.input_names[c - nx].clone()
                };
                self.singular.push(Singular { variable, stage: k });
            }
        }
        for ii in 0..m {
            self.t.store(self.a.phi_invd, st.here(), live[ii], invd[ii]);
            for jj in 0..ii {
                self.t.store(
                    self.a.phi_l,
                    st.here(),
                    packed_strict(live[ii], live[jj]),
                    l[ii][jj],
                );
            }
        }
        // Pieces of Y: U = L^-1 E', W = L^-1 D', F = L^-1 EF'
        let a = mat(&self.p.model.a);
        let b = mat(&self.p.model.b);
        let et: Option<SymMat> = (k < th).then(|| {
            live.iter()
                .map(|&c| {
                    (0..nx)
                        .map(|j| {
                            let e = if c < nx { a[j][c] } else { b[j][c - nx] };
                            match e {
                                Sym::C(v) => Sym::C(-v),
                                other => other,
                            }
                        })
                        .collect()
                })
                .collect()
        });
        let dt: Option<SymMat> = (k >= 1).then(|| {
            live.iter()
                .map(|&c| {
                    (0..nx)
                        .map(|j| if c == j { Sym::ONE } else { Sym::ZERO })
                        .collect()
                })
                .collect()
        });
        let ft: Option<SymMat> = (k == th && self.nf > 0).then(|| {
            live.iter()
                .map(|&c| {
                    self.p
                        .terminal
                        .iter()
                        .map(|term| if term.state == c { Sym::ONE } else { Sym::ZERO })
                        .collect()
                })
                .collect()
        });
        let u = et
            .as_ref()
            .map(|e| linalg::solve_lower_cols(&mut self.t, &l, e));
        let wm = dt
            .as_ref()
            .map(|d| linalg::solve_lower_cols(&mut self.t, &l, d));
        let fm = ft
            .as_ref()
            .map(|f| linalg::solve_lower_cols(&mut self.t, &l, f));
        // v = Phi^-1 rt_d, and y = L^-1 rt_d for the products below
        let rtd_live: Vec<Sym> = live.iter().map(|&c| rtd[c]).collect();
        let y = linalg::solve_lower(&mut self.t, &l, &rtd_live);
        let dy = linalg::scale(&mut self.t, &invd, &y);
        if let Some(u) = &u {
            let see = linalg::weighted_gram(&mut self.t, u, &invd, u, true);
            store_packed(&mut self.t, self.a.yee, st, &see);
            // E v = U' D^-1 L^-1 rt_d
            let ev = linalg::mat_t_vec(&mut self.t, u, &dy);
            for (i, v) in ev.into_iter().enumerate() {
                self.t.store(self.a.ev, st.here(), i, v);
            }
        }
        if let Some(wm) = &wm {
            let sdd = linalg::weighted_gram(&mut self.t, wm, &invd, wm, true);
            store_packed(&mut self.t, self.a.ydd, st, &sdd);
            let dv = linalg::mat_t_vec(&mut self.t, wm, &dy);
            for (i, v) in dv.into_iter().enumerate() {
                self.t.store(self.a.dv, st.here(), i, v);
            }
            if let Some(u) = &u {
                let sde = linalg::weighted_gram(&mut self.t, wm, &invd, u, false);
                for i in 0..nx {
                    for j in 0..nx {
                        self.t.store(self.a.yde, st.here(), i * nx + j, sde[i][j]);
                    }
                }
            }
            if let Some(fm) = &fm {
                let sdf = linalg::weighted_gram(&mut self.t, wm, &invd, fm, false);
                for i in 0..nx {
                    for j in 0..self.nf {
                        self.t.store(
                            self.a.ydf.expect("terminal"),
                            StageIndex::Fixed(0),
                            i * self.nf + j,
                            sdf[i][j],
                        );
                    }
                }
                let sff = linalg::weighted_gram(&mut self.t, fm, &invd, fm, true);
                for i in 0..self.nf {
                    for j in 0..=i {
                        self.t.store(
                            self.a.yff.expect("terminal"),
                            StageIndex::Fixed(0),
                            packed(i, j),
                            sff[i][j],
                        );
                    }
                }
                let fv = linalg::mat_t_vec(&mut self.t, fm, &dy);
                for (i, v) in fv.into_iter().enumerate() {
                    self.t
                        .store(self.a.fv.expect("terminal"), StageIndex::Fixed(0), i, v);
                }
            }
        }
    }

    fn iterate_fn(&mut self) -> Function {
        let th = self.horizon;
        let nf = self.nf;
        // The forward sweep is one loop: stage k+1's pieces of Y are formed
        // next to the step k of the block factorisation that needs them.
        self.per_stage(
            "soft rows eliminated, Phi_k = L D L', the stage's pieces of Y and beta",
            0..1,
            Self::stage_sig,
            false,
            &mut |d, st| d.prepare_stage(st),
        );
        self.per_stage(
            "stage k+1: soft rows eliminated, Phi = L D L', its pieces of Y and beta; then block k of Y's L D L' and the forward solve",
            0..th,
            Self::pair_sig,
            false,
            &mut |d, st| {
                d.prepare_stage(st.shifted(1));
                d.factor_y(st);
            },
        );
        if nf > 0 {
            self.factor_y_terminal();
            self.back_terminal();
        }
        self.per_stage(
            "back substitution for dnu",
            0..th,
            Self::pair_sig,
            true,
            &mut |d, st| d.back_y(st),
        );
        self.t.set_scalar(self.s.gamma, Sym::ZERO);
        self.per_stage(
            "Newton step dz = -Phi^-1 (rt_d + C' dnu), ds, and the step bound",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.step_stage(st),
        );
        self.line_search();
        let step = self.s.step;
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        me.if_then(
            |t| (t.load_scalar(step), CondKind::Gt, Sym::ZERO),
            |t| {
                std::mem::swap(t, &mut self.t);
                self.accept_step();
                std::mem::swap(t, &mut self.t);
            },
            |_| {},
        );
        self.t = me;
        let it = self.s.iterations;
        self.t.block("count the iteration", |t| {
            let n = t.load_scalar(it);
            let n1 = t.add(n, Sym::ONE);
            t.set_scalar(it, n1);
        });
        Function {
            name: "iterate".into(),
            doc: "One infeasible-start Newton iteration with the bounded line search (as fastmpc_codegen::reference::ReferenceSolver::iterate).".into(),
            body: self.t.take_body(),
            public: true,
        }
    }

    /// Move to the accepted trial point: z, s, nu by the step, the trial's
    /// residual pieces become the current ones, r_p scales by (1 - step).
    fn accept_step(&mut self) {
        let th = self.horizon;
        self.per_stage(
            "move to the trial point",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.update_stage(st),
        );
        let (step, n2, res2, rp2) = (self.s.step, self.s.n2, self.s.res2, self.s.rp2);
        self.t.block("residual norms at the new point", |t| {
            let s = t.load_scalar(step);
            let f = t.sub(Sym::ONE, s);
            let f2 = t.mul(f, f);
            let r = t.load_scalar(rp2);
            let rn = t.mul(f2, r);
            t.set_scalar(rp2, rn);
            let n = t.load_scalar(n2);
            t.set_scalar(res2, n);
        });
    }

    fn load_packed(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> SymMat {
        let mut m = linalg::zeros(n, n);
        for i in 0..n {
            for j in 0..=i {
                let v = self.t.load(arr, idx, packed(i, j));
                m[i][j] = v;
                m[j][i] = v;
            }
        }
        m
    }

    fn load_strict(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> SymMat {
        let mut m = linalg::zeros(n, n);
        for i in 0..n {
            for j in 0..i {
                m[i][j] = self.t.load(arr, idx, packed_strict(i, j));
            }
        }
        m
    }

    fn load_vec(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> Vec<Sym> {
        (0..n).map(|i| self.t.load(arr, idx, i)).collect()
    }

    /// Factor Schur block `yjj - X' diag(invd_prev) X` and solve; store into the given arrays.
    #[allow(clippy::too_many_arguments)]
    fn factor_block(
        &mut self,
        yjj: SymMat,
        beta: Vec<Sym>,
        prev: Option<(SymMat, Vec<Sym>, Vec<Sym>, SymMat)>,
        out_l: ArrayId,
        out_invd: ArrayId,
        out_hat: ArrayId,
        out_g: Option<ArrayId>,
        idx: StageIndex,
    ) {
        let n = yjj.len();
        let mut schur = yjj;
        let mut rhs = beta;
        if let Some((l_prev, invd_prev, yhat_prev, y_off)) = prev {
            // X = L_prev^-1 Y(prev, this)  (this is G')
            let x = linalg::solve_lower_cols(&mut self.t, &l_prev, &y_off);
            if let Some(g) = out_g {
                let cols = x[0].len();
                for i in 0..x.len() {
                    for j in 0..cols {
                        self.t.store(g, idx, i * cols + j, x[i][j]);
                    }
                }
            }
            let gram = linalg::weighted_gram(&mut self.t, &x, &invd_prev, &x, true);
            for i in 0..n {
                for j in 0..=i {
                    schur[i][j] = self.t.sub(schur[i][j], gram[i][j]);
                }
            }
            let gy = linalg::mat_t_vec(&mut self.t, &x, &yhat_prev);
            for i in 0..n {
                rhs[i] = self.t.sub(rhs[i], gy[i]);
            }
        }
        let (l, invd) = linalg::ldl(&mut self.t, &schur);
        for i in 0..n {
            self.t.store(out_invd, idx, i, invd[i]);
            for j in 0..i {
                self.t.store(out_l, idx, packed_strict(i, j), l[i][j]);
            }
        }
        let y = linalg::solve_lower(&mut self.t, &l, &rhs);
        let yhat = linalg::scale(&mut self.t, &invd, &y);
        for (i, v) in yhat.into_iter().enumerate() {
            self.t.store(out_hat, idx, i, v);
        }
    }

    fn factor_y(&mut self, st: Stage) {
        let j = st.representative();
        let nx = self.nx;
        // Y(j,j) = E_j Phi_j^-1 E_j' + D_(j+1) Phi_(j+1)^-1 D_(j+1)'
        let yee = self.load_packed(self.a.yee, st.here(), nx);
        let ydd = self.load_packed(self.a.ydd, st.at(1), nx);
        let mut yjj = linalg::zeros(nx, nx);
        for i in 0..nx {
            for c in 0..nx {
                yjj[i][c] = self.t.add(yee[i][c], ydd[i][c]);
            }
        }
        // beta_j = r_p,j - E_j v_j - D_(j+1) v_(j+1)
        let mut beta = Vec::with_capacity(nx);
        for i in 0..nx {
            let rp = self.t.load(self.a.rp, st.here(), i);
            let ev = self.t.load(self.a.ev, st.here(), i);
            let dv = self.t.load(self.a.dv, st.at(1), i);
            let b1 = self.t.sub(rp, ev);
            beta.push(self.t.sub(b1, dv));
        }
        let prev = (j >= 1).then(|| {
            let l_prev = self.load_strict(self.a.yl, st.at(-1), nx);
            let invd_prev = self.load_vec(self.a.yinvd, st.at(-1), nx);
            let yhat_prev = self.load_vec(self.a.yhat, st.at(-1), nx);
            let mut y_off = linalg::zeros(nx, nx);
            for (i, row) in y_off.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self.t.load(self.a.yde, st.here(), i * nx + c);
                }
            }
            (l_prev, invd_prev, yhat_prev, y_off)
        });
        let (yl, yinvd, yhat, g) = (self.a.yl, self.a.yinvd, self.a.yhat, self.a.g);
        self.factor_block(yjj, beta, prev, yl, yinvd, yhat, Some(g), st.here());
    }

    fn factor_y_terminal(&mut self) {
        let (nx, nf, th) = (self.nx, self.nf, self.horizon);
        let f0 = StageIndex::Fixed(0);
        let last = StageIndex::Fixed(th - 1);
        let (ydf, yff, fv, rpf) = (
            self.a.ydf.expect("t"),
            self.a.yff.expect("t"),
            self.a.fv.expect("t"),
            self.a.rpf.expect("t"),
        );
        let (gf, ylf, yinvdf, yhatf) = (
            self.a.gf.expect("t"),
            self.a.ylf.expect("t"),
            self.a.yinvdf.expect("t"),
            self.a.yhatf.expect("t"),
        );
        let mut body = |d: &mut Self| {
            let yffm = d.load_packed(yff, f0, nf);
            let mut beta = Vec::new();
            for i in 0..nf {
                let r = d.t.load(rpf, f0, i);
                let v = d.t.load(fv, f0, i);
                beta.push(d.t.sub(r, v));
            }
            let l_prev = d.load_strict(d.a.yl, last, nx);
            let invd_prev = d.load_vec(d.a.yinvd, last, nx);
            let yhat_prev = d.load_vec(d.a.yhat, last, nx);
            let mut y_off = linalg::zeros(nx, nf);
            for (i, row) in y_off.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = d.t.load(ydf, f0, i * nf + c);
                }
            }
            d.factor_block(
                yffm,
                beta,
                Some((l_prev, invd_prev, yhat_prev, y_off)),
                ylf,
                yinvdf,
                yhatf,
                Some(gf),
                f0,
            );
        };
        self.scoped(
            "terminal block of Y (paper appendix A): G_F, L_F D_F L_F', forward solve",
            &mut body,
        );
    }

    /// Trace `f` inside a block scope of the tracer.
    fn scoped(&mut self, comment: &str, f: &mut dyn FnMut(&mut Self)) {
        let mut t = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        t.block(comment.to_string(), |tt| {
            std::mem::swap(tt, &mut self.t);
            f(self);
            std::mem::swap(tt, &mut self.t);
        });
        self.t = t;
    }

    fn back_terminal(&mut self) {
        let nf = self.nf;
        let f0 = StageIndex::Fixed(0);
        let (ylf, yhatf, dnuf) = (
            self.a.ylf.expect("t"),
            self.a.yhatf.expect("t"),
            self.a.dnuf.expect("t"),
        );
        self.scoped("terminal multipliers: L_F' dnu_F = y-hat_F", &mut |d| {
            let l = d.load_strict(ylf, f0, nf);
            let yh = d.load_vec(yhatf, f0, nf);
            let x = linalg::solve_upper(&mut d.t, &l, &yh);
            for (i, v) in x.into_iter().enumerate() {
                d.t.store(dnuf, f0, i, v);
            }
        });
    }

    fn back_y(&mut self, st: Stage) {
        let j = st.representative();
        let (nx, nf, th) = (self.nx, self.nf, self.horizon);
        let l = self.load_strict(self.a.yl, st.here(), nx);
        let invd = self.load_vec(self.a.yinvd, st.here(), nx);
        let mut rhs = self.load_vec(self.a.yhat, st.here(), nx);
        // subtract D_j^-1 G_(j+1)' x_(j+1)
        let next: Option<(SymMat, Vec<Sym>)> = if j + 1 < th {
            let mut x = linalg::zeros(nx, nx);
            for (i, row) in x.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self.t.load(self.a.g, st.at(1), i * nx + c);
                }
            }
            Some((x, self.load_vec(self.a.dnu, st.at(1), nx)))
        } else if nf > 0 {
            let mut x = linalg::zeros(nx, nf);
            for (i, row) in x.iter_mut().enumerate() {
                for (c, e) in row.iter_mut().enumerate() {
                    *e = self
                        .t
                        .load(self.a.gf.expect("t"), StageIndex::Fixed(0), i * nf + c);
                }
            }
            Some((
                x,
                self.load_vec(self.a.dnuf.expect("t"), StageIndex::Fixed(0), nf),
            ))
        } else {
            None
        };
        if let Some((x, dn)) = next {
            let gx = linalg::mat_vec(&mut self.t, &x, &dn);
            for i in 0..nx {
                let s = self.t.mul(invd[i], gx[i]);
                rhs[i] = self.t.sub(rhs[i], s);
            }
        }
        let sol = linalg::solve_upper(&mut self.t, &l, &rhs);
        for (i, v) in sol.into_iter().enumerate() {
            self.t.store(self.a.dnu, st.here(), i, v);
        }
    }

    fn step_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, nu) = (self.nx, self.nu);
        let n = nx + nu;
        let live = self.live(k);
        let m = live.len();
        let ctd = self.c_transpose(k, st, self.a.dnu, self.a.dnuf);
        let mut rhs = Vec::with_capacity(m);
        for &c in &live {
            let r = self.t.load(self.a.rtd, st.here(), c);
            rhs.push(self.t.add(r, ctd[c]));
        }
        let mut l = linalg::zeros(m, m);
        let mut invd = Vec::with_capacity(m);
        for ii in 0..m {
            invd.push(self.t.load(self.a.phi_invd, st.here(), live[ii]));
            for jj in 0..ii {
                l[ii][jj] = self
                    .t
                    .load(self.a.phi_l, st.here(), packed_strict(live[ii], live[jj]));
            }
        }
        let y = linalg::solve_lower(&mut self.t, &l, &rhs);
        let dy = linalg::scale(&mut self.t, &invd, &y);
        let x = linalg::solve_upper(&mut self.t, &l, &dy);
        let mut dz = vec![Sym::ZERO; n];
        for (ii, &c) in live.iter().enumerate() {
            dz[c] = self.t.neg(x[ii]);
        }
        self.store_z(st, k, self.a.dx, self.a.ddu, &dz);
        // d(2Hz + g + C'nu) = 2H dz + C'dnu
        let two_hdz = self.two_h(k, st, &dz, false);
        for &c in &live {
            let v = self.t.add(two_hdz[c], ctd[c]);
            self.t.store(self.a.dlin, st.here(), c, v);
        }
        // rows: ds, dt, and gamma = max(-dt/t, -ds/s)
        let rows = self.rows[k].clone();
        let mut gamma = self.t.load_scalar(self.s.gamma);
        for (i, r) in rows.iter().enumerate() {
            let (terms, _) = self.row_numbers(r, st);
            let adz = self.row_dot(&terms, &dz);
            let inv_t = self.t.load(self.a.inv_t.expect("rows"), st.here(), i);
            let dt = match r.soft {
                Some((_, si)) => {
                    let rs = self.t.load(self.a.rs.expect("soft"), st.here(), si);
                    let h = self.t.load(self.a.h_row.expect("soft"), st.here(), si);
                    let inv_hss = self.t.load(self.a.hss.expect("soft"), st.here(), si);
                    // ds = -(r_s - h a'dz) / H_ss
                    let hadz = self.t.mul(h, adz);
                    let num = self.t.sub(hadz, rs);
                    let ds = self.t.mul(num, inv_hss);
                    self.t.store(self.a.ds.expect("soft"), st.here(), si, ds);
                    let inv_s = self.t.load(self.a.inv_s.expect("soft"), st.here(), si);
                    let q = self.t.mul(ds, inv_s);
                    let nq = self.t.neg(q);
                    gamma = self.t.max(gamma, nq);
                    self.t.sub(ds, adz)
                }
                None => self.t.neg(adz),
            };
            self.t.store(self.a.dt_row.expect("rows"), st.here(), i, dt);
            let q = self.t.mul(dt, inv_t);
            let nq = self.t.neg(q);
            gamma = self.t.max(gamma, nq);
        }
        self.t.set_scalar(self.s.gamma, gamma);
    }

    fn line_search(&mut self) {
        let s = &self.s;
        let (step, ok, gamma, capped, n2, rp2, res2, left) =
            (s.step, s.ok, s.gamma, s.capped, s.n2, s.rp2, s.res2, s.left);
        let st = &self.p.settings;
        let (beta, alpha, m) = (st.beta, st.alpha, st.max_backtracks);
        self.t.comment(format!(
            "line search, phase 1: shrink until strictly feasible (step * gamma < 1), at most {m} times; \
             then {FRACTION_TO_BOUNDARY} of the way to the nearest boundary"
        ));
        self.t.set_scalar(step, Sym::ONE);
        self.t.set_scalar(ok, Sym::ZERO);
        self.t.repeat(Count::Fixed(m), |t| {
            t.if_then(
                |t| {
                    let s = t.load_scalar(step);
                    let g = t.load_scalar(gamma);
                    (t.mul(s, g), CondKind::Lt, Sym::ONE)
                },
                |t| {
                    t.set_scalar(ok, Sym::ONE);
                    t.break_loop();
                },
                |_| {},
            );
            let s = t.load_scalar(step);
            let s2 = t.mul(s, Sym::C(beta));
            t.set_scalar(step, s2);
        });
        // Not feasible after M shrinks: the fraction of the way to the
        // nearest boundary (capped; 0 when gamma is infinite).
        self.t.if_then(
            |t| (t.load_scalar(ok), CondKind::Lt, Sym::C(0.5)),
            |t| {
                let g = t.load_scalar(gamma);
                let s = t.div(Sym::C(FRACTION_TO_BOUNDARY), g);
                t.set_scalar(step, s);
                t.set_scalar(capped, Sym::ONE);
            },
            |_| {},
        );
        self.t.comment(format!(
            "line search, phase 2: shrink until ||r|| decreases by (1 - {alpha} step), at most {m} times; \
             the residual at the last step tried is the one at the new point"
        ));
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        me.if_then(
            |t| (t.load_scalar(step), CondKind::Gt, Sym::ZERO),
            |t| {
                t.set_scalar(ok, Sym::ZERO);
                t.set_scalar(left, Sym::C(m as f64));
                t.repeat(Count::Fixed(m + 1), |t| {
                    // r_p along the step is (1 - step) r_p, since C dz = -r_p
                    let s = t.load_scalar(step);
                    let one_minus = t.sub(Sym::ONE, s);
                    let sq = t.mul(one_minus, one_minus);
                    let r = t.load_scalar(rp2);
                    let start = t.mul(sq, r);
                    t.set_scalar(n2, start);
                    std::mem::swap(t, &mut self.t);
                    let th = self.horizon;
                    self.per_stage(
                        "residual at the trial step",
                        0..th + 1,
                        Self::stage_sig,
                        false,
                        &mut |d, st| d.point_residual(st, true),
                    );
                    std::mem::swap(t, &mut self.t);
                    // After M shrinks the step is taken untested (capped).
                    t.if_then(
                        |t| (t.load_scalar(left), CondKind::Lt, Sym::C(0.5)),
                        |t| t.break_loop(),
                        |_| {},
                    );
                    t.if_then(
                        |t| {
                            let s = t.load_scalar(step);
                            let a = t.mul(Sym::C(alpha), s);
                            let f = t.sub(Sym::ONE, a);
                            let f2 = t.mul(f, f);
                            let r = t.load_scalar(res2);
                            let bound = t.mul(f2, r);
                            (t.load_scalar(n2), CondKind::Le, bound)
                        },
                        |t| {
                            t.set_scalar(ok, Sym::ONE);
                            t.break_loop();
                        },
                        |_| {},
                    );
                    let l = t.load_scalar(left);
                    let l1 = t.sub(l, Sym::ONE);
                    t.set_scalar(left, l1);
                    let s = t.load_scalar(step);
                    let s2 = t.mul(s, Sym::C(beta));
                    t.set_scalar(step, s2);
                });
                t.if_then(
                    |t| (t.load_scalar(ok), CondKind::Lt, Sym::C(0.5)),
                    |t| t.set_scalar(capped, Sym::ONE),
                    |_| {},
                );
            },
            |_| {},
        );
        self.t = me;
    }

    fn update_stage(&mut self, st: Stage) {
        let k = st.representative();
        let (nx, th) = (self.nx, self.horizon);
        let step = self.t.load_scalar(self.s.step);
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let dz = self.load_z(st, k, self.a.dx, self.a.ddu);
        let mut nz = z.clone();
        for c in self.live(k) {
            nz[c] = self.t.fma(z[c], step, dz[c]);
        }
        self.store_z(st, k, self.a.x, self.a.du, &nz);
        let soft = self.rows[k].iter().filter(|r| r.soft.is_some()).count();
        if let (Some(s), Some(ds)) = (self.a.s, self.a.ds) {
            for i in 0..soft {
                let v = self.t.load(s, st.here(), i);
                let d = self.t.load(ds, st.here(), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(s, st.here(), i, nv);
            }
        }
        if k < th {
            for i in 0..nx {
                let v = self.t.load(self.a.nu, st.here(), i);
                let d = self.t.load(self.a.dnu, st.here(), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(self.a.nu, st.here(), i, nv);
            }
        } else if let (Some(nuf), Some(dnuf)) = (self.a.nuf, self.a.dnuf) {
            for i in 0..self.nf {
                let v = self.t.load(nuf, StageIndex::Fixed(0), i);
                let d = self.t.load(dnuf, StageIndex::Fixed(0), i);
                let nv = self.t.fma(v, step, d);
                self.t.store(nuf, StageIndex::Fixed(0), i, nv);
            }
        }
        // the trial's residual pieces become the current ones
        let copy = |d: &mut Self, from: Option<ArrayId>, to: Option<ArrayId>, cols: &[usize]| {
            if let (Some(f), Some(t)) = (from, to) {
                for &c in cols {
                    let v = d.t.load(f, st.here(), c);
                    d.t.store(t, st.here(), c, v);
                }
            }
        };
        let rows: Vec<usize> = (0..self.rows[k].len()).collect();
        let live = self.live(k);
        let a = &self.a;
        let pairs = [
            (a.t_try, a.t_row, rows),
            (Some(a.rlin_try), Some(a.rlin), live),
        ];
        for (f, t, cols) in pairs {
            copy(self, f, t, &cols);
        }
        // r_p at the new point: (1 - step) r_p
        let one_minus = self.t.sub(Sym::ONE, step);
        if k < th {
            for i in 0..nx {
                let r = self.t.load(self.a.rp, st.here(), i);
                let v = self.t.mul(one_minus, r);
                self.t.store(self.a.rp, st.here(), i, v);
            }
        } else if let Some(rpf) = self.a.rpf {
            for i in 0..self.nf {
                let r = self.t.load(rpf, StageIndex::Fixed(0), i);
                let v = self.t.mul(one_minus, r);
                self.t.store(rpf, StageIndex::Fixed(0), i, v);
            }
        }
    }

    fn finish_fn(&mut self) -> Function {
        let th = self.horizon;
        self.t.set_scalar(self.s.fin, Sym::ZERO);
        self.per_stage(
            "0 * v summed over the solution: NaN iff some v is not finite",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.finite_stage(st),
        );
        let s = &self.s;
        let (res2, rp2, primal, dual, fin, finite) =
            (s.res2, s.rp2, s.primal, s.dual, s.fin, s.finite);
        self.t.block("status: residual norms at the returned point (kept from its line search) and finiteness", |t| {
            let r = t.load_scalar(res2);
            let p = t.load_scalar(rp2);
            let d = t.sub(r, p);
            let d0 = t.max(d, Sym::ZERO);
            let pn = t.sqrt(p);
            let dn = t.sqrt(d0);
            t.set_scalar(primal, pn);
            t.set_scalar(dual, dn);
            t.set_scalar(finite, Sym::ZERO);
        });
        self.t.if_then(
            |t| (t.load_scalar(fin), CondKind::Le, Sym::ZERO),
            |t| t.set_scalar(finite, Sym::ONE),
            |_| {},
        );
        Function {
            name: "finish".into(),
            doc: "The status of a solve: residual norms at the returned point and whether it is finite.".into(),
            body: self.t.take_body(),
            public: true,
        }
    }

    fn finite_stage(&mut self, st: Stage) {
        let k = st.representative();
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let mut acc = self.t.load_scalar(self.s.fin);
        let mut add0 = |t: &mut Tracer, v: Sym| {
            // 0 * v is 0 for finite v and NaN otherwise; NaN survives the sum.
            if let Sym::T(_) = v {
                let z0 = t.mul_unfolded(v, Sym::ZERO);
                acc = t.add(acc, z0);
            }
        };
        for c in self.live(k) {
            add0(&mut self.t, z[c]);
        }
        if k < self.horizon {
            for i in 0..self.nx {
                let v = self.t.load(self.a.nu, st.here(), i);
                add0(&mut self.t, v);
            }
        }
        if let Some(s) = self.a.s {
            let count = self.rows[k].iter().filter(|r| r.soft.is_some()).count();
            for i in 0..count {
                let v = self.t.load(s, st.here(), i);
                add0(&mut self.t, v);
            }
        }
        self.t.set_scalar(self.s.fin, acc);
    }
}

fn pos(live: &[usize], c: usize) -> usize {
    live.iter()
        .position(|&x| x == c)
        .expect("column of a live variable")
}

fn store_packed(t: &mut Tracer, arr: ArrayId, st: Stage, m: &SymMat) {
    for i in 0..m.len() {
        for j in 0..=i {
            t.store(arr, st.here(), packed(i, j), m[i][j]);
        }
    }
}
