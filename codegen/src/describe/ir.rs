//! The solver description: a small imperative program over fixed-size
//! arrays, with straight-line stage kernels in three-address form, bounded
//! loops and nothing else. Every emitter prints this one program (Rust, C)
//! and the interpreter runs it, so the implementations cannot drift apart.

/// A temporary: an immutable local defined once by [`Stmt::Let`].
pub type TempId = u32;

/// A workspace scalar (a named `f64` field of the workspace).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ScalarId(pub usize);
/// A workspace array `[[f64; width]; stages]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ArrayId(pub usize);
/// A field of the parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub usize);
/// A loop variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LoopId(pub usize);

impl LoopId {
    /// The name of an element loop's variable in every emitted language
    /// (`i<n>`), so the Rust and the C printers cannot drift apart.
    pub fn name(self) -> String {
        format!("i{}", self.0)
    }
}
/// A function of the program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FunctionId(pub usize);
/// A kernel accumulator: a mutable local scalar of one function (declared
/// by [`Stmt::Acc`], a register in the emitted code), so a dense kernel
/// sums a tile of outputs without a load and a store of the workspace per
/// multiply-add. Numbered once for the whole program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct AccId(pub usize);

impl AccId {
    /// The name of the accumulator's local in every emitted language
    /// (`acc<n>`).
    pub fn name(self) -> String {
        format!("acc{}", self.0)
    }
}

/// An operand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Atom {
    Num(f64),
    Temp(TempId),
}

/// The first index of an array access: a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StageIndex {
    Fixed(usize),
    /// `var + offset`.
    Loop {
        var: LoopId,
        offset: isize,
    },
}

/// An index within a stage: `base + sum stride * var` over the variables of
/// enclosing element loops ([`Stmt::Loop`]); a plain number outside them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Col {
    pub base: usize,
    pub terms: [Option<(LoopId, usize)>; 2],
}

impl Col {
    /// The fixed index `base`.
    pub const fn fixed(base: usize) -> Col {
        Col {
            base,
            terms: [None, None],
        }
    }

    /// `self + stride * var` (a stride of 0 adds nothing).
    pub fn plus(mut self, var: LoopId, stride: usize) -> Col {
        if stride == 0 {
            return self;
        }
        let slot = self
            .terms
            .iter_mut()
            .find(|t| t.is_none())
            .expect("an index of at most two loop variables");
        *slot = Some((var, stride));
        self
    }

    /// The fixed index, when no loop variable enters.
    pub fn as_fixed(self) -> Option<usize> {
        self.terms.iter().all(Option::is_none).then_some(self.base)
    }

    /// The loop variables with their strides.
    pub fn vars(&self) -> impl Iterator<Item = (LoopId, usize)> + '_ {
        self.terms.iter().flatten().copied()
    }

    /// The index as an expression of the loop variables, the same text in
    /// Rust and C: `stride * i<n> + ... + base`, a stride of 1 and a base of
    /// 0 left out.
    pub fn expr(self) -> String {
        let mut parts: Vec<String> = self
            .vars()
            .map(|(v, s)| match s {
                1 => v.name(),
                s => format!("{s} * {}", v.name()),
            })
            .collect();
        if self.base > 0 || parts.is_empty() {
            parts.push(self.base.to_string());
        }
        parts.join(" + ")
    }

    /// The index with each variable at its value.
    pub fn eval(&self, value: impl Fn(LoopId) -> usize) -> usize {
        self.vars()
            .fold(self.base, |acc, (v, s)| acc + s * value(v))
    }
}

impl From<usize> for Col {
    fn from(base: usize) -> Col {
        Col::fixed(base)
    }
}

/// `array[stage][col]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Place {
    pub array: ArrayId,
    pub stage: StageIndex,
    pub col: Col,
}

/// One of the program's constant matrices ([`Program::consts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ConstId(pub usize);

/// An end of an element loop: a number, or an enclosing loop's variable
/// plus an offset (triangular loops).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bound {
    Fixed(usize),
    Var { var: LoopId, offset: usize },
}

impl Bound {
    /// The end as an expression, the same text in Rust and C: `n`, `i<n>`
    /// or `i<n> + offset`.
    pub fn expr(self) -> String {
        match self {
            Bound::Fixed(n) => n.to_string(),
            Bound::Var { var, offset: 0 } => var.name(),
            Bound::Var { var, offset } => format!("{} + {offset}", var.name()),
        }
    }

    pub fn eval(self, value: impl Fn(LoopId) -> usize) -> usize {
        match self {
            Bound::Fixed(n) => n,
            Bound::Var { var, offset } => value(var) + offset,
        }
    }

    fn var(self) -> Option<LoopId> {
        match self {
            Bound::Fixed(_) => None,
            Bound::Var { var, .. } => Some(var),
        }
    }
}

/// An element of a parameter: `stage` is the parameter's own first index
/// (only for staged parameters), `col` the flat index of the rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ParamPlace {
    pub param: ParamId,
    pub stage: Option<StageIndex>,
    pub col: usize,
}

/// Right-hand side of a [`Stmt::Let`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    Add(Atom, Atom),
    Sub(Atom, Atom),
    Mul(Atom, Atom),
    Div(Atom, Atom),
    Neg(Atom),
    Min(Atom, Atom),
    Max(Atom, Atom),
    Sqrt(Atom),
    /// `(±a) b + (±c)` rounded once (IEEE 754 fusedMultiplyAdd: C99 `fma`,
    /// Rust's `mul_add`): what [`super::fuse`] makes of a product used once
    /// by an addition or subtraction under `[solver] fma = true`.
    MulAdd {
        a: Atom,
        b: Atom,
        c: Atom,
        negate_product: bool,
        negate_addend: bool,
    },
    Load(Place),
    LoadParam(ParamPlace),
    LoadScalar(ScalarId),
    /// The value of an accumulator ([`Stmt::Acc`]) at this point.
    LoadAcc(AccId),
    /// `consts[matrix][row][col]`, indices affine in element-loop variables.
    LoadConst {
        matrix: ConstId,
        row: Col,
        col: Col,
    },
}

impl Op {
    /// Floating-point operations this op costs (loads and moves are free;
    /// a fused multiply-add is the two it replaces).
    pub fn flops(&self) -> usize {
        Operation::of(self).flops()
    }
}

/// A comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cond {
    Lt(Atom, Atom),
    Le(Atom, Atom),
    Gt(Atom, Atom),
}

/// How many times a [`Stmt::Repeat`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    Fixed(usize),
    /// The caller's iteration count, capped at `max`.
    Iterations {
        max: usize,
    },
}

/// A statement.
#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    /// A comment for the reader, printed above what follows.
    Comment(String),
    Let(TempId, Op),
    Store(Place, Atom),
    SetScalar(ScalarId, Atom),
    /// `let mut acc = init;`: declares an accumulator, readable and
    /// updatable in the rest of the enclosing body (nested bodies included).
    Acc(AccId, Atom),
    /// `acc += value` (`acc -= value` when `sub`): one rounded operation.
    /// With `times`, `acc ± value * times` rounded once (a fused
    /// multiply-add, [`super::fuse`]).
    Accumulate {
        acc: AccId,
        sub: bool,
        value: Atom,
        times: Option<Atom>,
    },
    /// `for var in start..end` (or reversed), over stages.
    For {
        var: LoopId,
        start: usize,
        end: usize,
        reverse: bool,
        body: Vec<Stmt>,
    },
    /// `for var in start..end` (or reversed) over elements within a stage:
    /// the dense kernels (`describe/kernel.rs`). Indices [`Col`] use `var`.
    Loop {
        var: LoopId,
        start: Bound,
        end: Bound,
        reverse: bool,
        body: Vec<Stmt>,
    },
    /// A bounded loop whose index is not used (Newton iterations, backtracking).
    Repeat {
        count: Count,
        body: Vec<Stmt>,
    },
    If {
        cond: Cond,
        then: Vec<Stmt>,
        otherwise: Vec<Stmt>,
    },
    /// Leave the innermost [`Stmt::Repeat`].
    Break,
    Call(FunctionId),
    /// A scope for temporaries, with a heading comment.
    Block {
        comment: String,
        body: Vec<Stmt>,
    },
}

/// `[[f64; width]; stages]` in the workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub name: String,
    pub doc: String,
    pub stages: usize,
    pub width: usize,
}

/// Shape of a parameter field.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamShape {
    Scalar,
    Vector(usize),
    /// `[[..; dims]; stages]`, e.g. polytope coefficients per stage.
    Staged {
        stages: usize,
        dims: Vec<usize>,
    },
}

impl ParamShape {
    /// Number of `f64` per stage (or in all, when not staged).
    pub fn inner_len(&self) -> usize {
        match self {
            ParamShape::Scalar => 1,
            ParamShape::Vector(n) => *n,
            ParamShape::Staged { dims, .. } => dims.iter().product(),
        }
    }

    /// Number of `f64` in all (every stage of a staged parameter).
    pub fn total_len(&self) -> usize {
        match self {
            ParamShape::Staged { stages, .. } => stages * self.inner_len(),
            _ => self.inner_len(),
        }
    }
}

/// What a parameter is, so a consumer never guesses it from the name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// The measured state x(0).
    X0,
    /// The disturbance estimate w, added to every predicted step.
    Disturbance,
    /// The target state xS of the tracking cost.
    Target,
    /// A run-time box bound: entry `slot` of `Problem::bound_slots`.
    Bound { slot: usize, upper: bool },
    /// The coefficients `a_i` of polytope group `group`, per stage.
    PolytopeCoefficients { group: usize },
    /// The offsets `b_i` of polytope group `group`, per stage.
    PolytopeOffsets { group: usize },
    /// The run-time `A` of one axis (row-major), one per solve or per stage.
    ModelA,
    /// The run-time `B` of one axis.
    ModelB,
    /// A run-time diagonal weight of one axis (`q`, `r` or `qf`).
    Weight,
}

impl ParamKind {
    /// A run-time box bound (one `f64` field each, listed by `BOUND_NAMES`).
    pub fn is_bound(self) -> bool {
        matches!(self, ParamKind::Bound { .. })
    }
}

/// A field of the parameters struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    pub doc: String,
    pub shape: ParamShape,
    pub kind: ParamKind,
}

/// A workspace scalar field.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    pub name: String,
    pub doc: String,
}

/// A function: a body and a doc comment.
#[derive(Debug, Clone, PartialEq)]
pub struct Function {
    pub name: String,
    pub doc: String,
    pub body: Vec<Stmt>,
    /// Public in the emitted API (else private to the module).
    pub public: bool,
}

/// A named constant matrix for the user (the model, the eq. 10 matrix).
#[derive(Debug, Clone, PartialEq)]
pub struct ConstMatrix {
    pub name: String,
    pub doc: String,
    pub rows: Vec<Vec<f64>>,
}

/// The whole description of one solver.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub name: String,
    pub nx: usize,
    pub nu: usize,
    pub ny: usize,
    pub horizon: usize,
    pub n_terminal: usize,
    pub iterations: usize,
    pub max_iterations: usize,
    pub kappa: f64,
    pub gap_bound: f64,
    /// Largest `||r_p||` of a returned point with a good status.
    pub primal_tolerance: f64,
    /// How the Newton system is factored (Schur or Riccati, never auto).
    pub factorization: crate::spec::problem::Factorization,
    /// The floating-point type the emitters print (constants stay f64 here
    /// and are rounded once when printed).
    pub precision: crate::spec::problem::Precision,
    /// Whether products used once by an addition are fused ([`Op::MulAdd`]).
    pub fma: bool,
    pub arrays: Vec<Array>,
    pub scalars: Vec<Scalar>,
    pub params: Vec<Param>,
    pub functions: Vec<Function>,
    pub consts: Vec<ConstMatrix>,
    /// Where the pieces the emitters expose live.
    pub layout: Layout,
}

/// Where the API's values live in the workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// x(k) for k = 0..=T (x(0) is a copy of x0).
    pub x: ArrayId,
    /// du(k) for k = 0..T (stage T unused).
    pub du: ArrayId,
    /// Dynamics multipliers per block, and the terminal ones.
    pub nu: ArrayId,
    pub nu_terminal: Option<ArrayId>,
    /// Soft-row slacks per stage.
    pub slack: Option<ArrayId>,
    /// Soft rows per stage (for reading `slack`).
    pub soft_rows: Vec<usize>,
    pub solve: FunctionId,
    /// Checks the parameters before any arithmetic (`solve` runs it first).
    pub check: FunctionId,
    pub start: FunctionId,
    pub iterate: FunctionId,
    pub finish: FunctionId,
    /// Whether the workspace holds a warm start (only where the spec
    /// warm-starts: `solver.warm_start = false` has none).
    pub warm: Option<ScalarId>,
    /// Status fields.
    pub status_primal: ScalarId,
    pub status_dual: ScalarId,
    pub status_start: ScalarId,
    pub status_capped: ScalarId,
    pub status_finite: ScalarId,
    /// 1 when every iteration's factorisation gave a direction.
    pub status_factored: ScalarId,
    /// The solve's [`crate::spec::problem::StatusCode`], as its value.
    pub status_code: ScalarId,
    pub status_iterations: ScalarId,
    /// 1 when the last `check_params` accepted the parameters.
    pub params_ok: ScalarId,
}

impl Program {
    pub fn function(&self, id: FunctionId) -> &Function {
        &self.functions[id.0]
    }

    /// Floating-point operations of one run of `id` (loops multiplied out; a
    /// backtracking loop counts once, i.e. the full step accepted).
    pub fn flops(&self, id: FunctionId) -> usize {
        self.counts(id).flops
    }

    /// What one run of `id` executes, counted as [`Program::flops`] counts.
    pub fn counts(&self, id: FunctionId) -> Counts {
        self.tally(id)
    }

    /// The counting walk every count of a description shares: one run of
    /// `id` with element loops multiplied out (their bounds evaluated with
    /// the enclosing loops' values), a [`Stmt::Repeat`] of Newton iterations
    /// `iterations` times and a backtracking loop once (the full step
    /// accepted), and of a test the branch with more flops. `T` says what is
    /// added up: a total ([`Counts`]), or one by section.
    pub fn tally<T: Tally>(&self, id: FunctionId) -> T {
        let mut out = T::default();
        let body = &self.function(id).body;
        self.tally_in(body, 1, &Site::default(), &mut Vec::new(), &mut out);
        out
    }

    fn tally_in<T: Tally>(
        &self,
        body: &[Stmt],
        times: usize,
        site: &Site,
        env: &mut Vec<(LoopId, usize)>,
        out: &mut T,
    ) {
        // A comment names the section of what follows it in this body.
        let mut here = site.clone();
        for s in body {
            match s {
                Stmt::Comment(c) => here.section = heading(c),
                Stmt::Let(_, op) => out.add(&here, Operation::of(op), times),
                Stmt::Accumulate { times: None, .. } => {
                    out.add(&here, Operation::Arithmetic, times)
                }
                Stmt::Accumulate { times: Some(_), .. } => out.add(&here, Operation::Fused, times),
                Stmt::Store(..) | Stmt::SetScalar(..) => out.add(&here, Operation::Store, times),
                Stmt::For {
                    start, end, body, ..
                } => self.tally_in(body, times * (end - start), &here, env, out),
                Stmt::Loop {
                    var,
                    start,
                    end,
                    body,
                    ..
                } => {
                    let value = |env: &Vec<(LoopId, usize)>, v: LoopId| {
                        env.iter()
                            .rev()
                            .find(|(w, _)| *w == v)
                            .map_or(0, |&(_, x)| x)
                    };
                    let (a, b) = (start.eval(|v| value(env, v)), end.eval(|v| value(env, v)));
                    let kernel = Site {
                        kernel: true,
                        ..here.clone()
                    };
                    if !bounds_use(body, *var) {
                        let n = b.saturating_sub(a);
                        self.tally_in(body, times * n, &kernel, env, out);
                        continue;
                    }
                    for x in a..b {
                        env.push((*var, x));
                        self.tally_in(body, times, &kernel, env, out);
                        env.pop();
                    }
                }
                Stmt::Repeat { count, body } => {
                    let n = match count {
                        Count::Fixed(_) => 1,
                        Count::Iterations { .. } => self.iterations,
                    };
                    self.tally_in(body, times * n, &here, env, out)
                }
                Stmt::If {
                    then, otherwise, ..
                } => {
                    let (mut a, mut b) = (T::default(), T::default());
                    self.tally_in(then, times, &here, env, &mut a);
                    self.tally_in(otherwise, times, &here, env, &mut b);
                    out.merge(if b.flops() > a.flops() { &b } else { &a });
                }
                Stmt::Call(f) => {
                    let body = &self.function(*f).body;
                    self.tally_in(body, times, &here, &mut Vec::new(), out)
                }
                Stmt::Block { comment, body } => {
                    let block = Site {
                        section: heading(comment),
                        ..here.clone()
                    };
                    self.tally_in(body, times, &block, env, out)
                }
                Stmt::Acc(..) | Stmt::Break => {}
            }
        }
    }

    /// Bytes of the workspace (arrays and scalars, f64 each).
    pub fn workspace_bytes(&self) -> usize {
        self.precision.bytes()
            * (self
                .arrays
                .iter()
                .map(|a| a.stages * a.width)
                .sum::<usize>()
                + self.scalars.len())
    }
}

/// What a statement costs, as the counts tell apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// An addition, subtraction, multiplication, negation, min or max.
    Arithmetic,
    /// A fused multiply-add: two flops, one operation.
    Fused,
    Division,
    SquareRoot,
    /// A read of the workspace, the parameters or the constants.
    Load,
    /// A write of the workspace.
    Store,
    /// A read of an accumulator: a register, free.
    Free,
}

impl Operation {
    pub fn of(op: &Op) -> Self {
        match op {
            Op::Div(..) => Operation::Division,
            Op::Sqrt(_) => Operation::SquareRoot,
            Op::Load(_) | Op::LoadParam(_) | Op::LoadScalar(_) | Op::LoadConst { .. } => {
                Operation::Load
            }
            Op::LoadAcc(_) => Operation::Free,
            Op::MulAdd { .. } => Operation::Fused,
            _ => Operation::Arithmetic,
        }
    }

    /// The floating-point operations it counts as ([`Op::flops`]).
    pub fn flops(self) -> usize {
        match self {
            Operation::Arithmetic | Operation::Division | Operation::SquareRoot => 1,
            Operation::Fused => 2,
            Operation::Load | Operation::Store | Operation::Free => 0,
        }
    }

    /// Whether it is a floating-point operation.
    pub fn is_flop(self) -> bool {
        self.flops() > 0
    }
}

/// Where an operation of [`Program::tally`] is.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Site {
    /// The first line of the comment heading the enclosing block or loop.
    pub section: String,
    /// Inside an element loop (a dense kernel, `describe/kernel.rs`), not
    /// unrolled code.
    pub kernel: bool,
}

/// What [`Program::tally`] adds up.
pub trait Tally: Default {
    /// `times` operations `what` at `site`.
    fn add(&mut self, site: &Site, what: Operation, times: usize);
    /// Add everything `other` counted.
    fn merge(&mut self, other: &Self);
    /// The flops counted so far (which branch of a test is the longer).
    fn flops(&self) -> usize;
}

/// The operations of a run, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Floating-point operations, divisions and square roots included (a
    /// fused multiply-add counts two).
    pub flops: usize,
    /// Fused multiply-adds (each two of `flops`).
    pub fused: usize,
    /// The flops inside dense kernels' element loops (the rest is unrolled).
    pub kernel_flops: usize,
    pub divisions: usize,
    pub square_roots: usize,
    pub loads: usize,
    pub stores: usize,
}

impl Tally for Counts {
    fn add(&mut self, site: &Site, what: Operation, times: usize) {
        self.flops += what.flops() * times;
        if site.kernel {
            self.kernel_flops += what.flops() * times;
        }
        match what {
            Operation::Fused => self.fused += times,
            Operation::Division => self.divisions += times,
            Operation::SquareRoot => self.square_roots += times,
            Operation::Load => self.loads += times,
            Operation::Store => self.stores += times,
            Operation::Arithmetic | Operation::Free => {}
        }
    }

    fn merge(&mut self, other: &Self) {
        self.flops += other.flops;
        self.fused += other.fused;
        self.kernel_flops += other.kernel_flops;
        self.divisions += other.divisions;
        self.square_roots += other.square_roots;
        self.loads += other.loads;
        self.stores += other.stores;
    }

    fn flops(&self) -> usize {
        self.flops
    }
}

/// A section's name: the first line of its heading comment.
pub fn heading(comment: &str) -> String {
    comment
        .lines()
        .next()
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// Whether a loop nested in `body` has a bound that reads `var`.
fn bounds_use(body: &[Stmt], var: LoopId) -> bool {
    let mut found = false;
    walk(body, &mut |s| {
        if let Stmt::Loop { start, end, .. } = s
            && (start.var() == Some(var) || end.var() == Some(var))
        {
            found = true;
        }
    });
    found
}

/// Call `f` on every statement of `body`, nested ones included, in order.
pub fn walk(body: &[Stmt], f: &mut dyn FnMut(&Stmt)) {
    for s in body {
        f(s);
        match s {
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => walk(body, f),
            Stmt::If {
                then, otherwise, ..
            } => {
                walk(then, f);
                walk(otherwise, f);
            }
            _ => {}
        }
    }
}
