//! An interpreter of the solver description: runs a [`Program`] directly, so
//! the description can be checked against the reference solver without
//! compiling the emitted code (and the emitted code against both).
//!
//! It runs in either precision ([`Float`]): f64, what the emitted f64
//! solvers compute, or f32, single precision, where every operation rounds
//! to f32 and every constant of the description (computed in f64 when the
//! description was traced) and every parameter is rounded to f32 once, as
//! the emitted f32 code does.

use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::ir::*;
use super::prune::op_atoms;
use super::validate::Invalid;

/// The arithmetic of one precision: IEEE add, subtract, multiply, divide,
/// negate and square root, each correctly rounded to the type.
pub trait Float:
    Copy
    + Debug
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + 'static
{
    const ZERO: Self;
    /// The nearest value of the type (round to nearest, ties to even).
    fn from_f64(x: f64) -> Self;
    /// Exact: every value of the type is an f64.
    fn to_f64(self) -> f64;
    fn sqrt(self) -> Self;
    /// `self * b + c` rounded once (IEEE 754 fusedMultiplyAdd).
    fn mul_add(self, b: Self, c: Self) -> Self;
}

impl Float for f64 {
    const ZERO: f64 = 0.0;
    fn from_f64(x: f64) -> f64 {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    fn mul_add(self, b: f64, c: f64) -> f64 {
        f64::mul_add(self, b, c)
    }
}

impl Float for f32 {
    const ZERO: f32 = 0.0;
    fn from_f64(x: f64) -> f32 {
        x as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    fn mul_add(self, b: f32, c: f32) -> f32 {
        f32::mul_add(self, b, c)
    }
}

/// The state of an interpreted solver: workspace arrays and scalars, in
/// precision `F`.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine<F: Float = f64> {
    pub arrays: Vec<Vec<Vec<F>>>,
    pub scalars: Vec<F>,
    /// The operations run so far, by kind.
    pub executed: Executed,
}

/// Operations run by a [`Machine`], by kind (what a cycle estimate of the
/// emitted code needs: divisions and square roots cost more than the rest).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Executed {
    /// Additions, subtractions, multiplications, negations, min and max.
    pub simple: u64,
    pub divisions: u64,
    pub square_roots: u64,
}

/// Flat parameter values, one `Vec<f64>` per [`Param`] (staged ones stage-major).
pub type ParamValues = Vec<Vec<f64>>;

enum Flow {
    Next,
    Break,
}

impl Machine<f64> {
    /// A zeroed f64 workspace, as the emitted `new()` makes, for a program
    /// [`Program::validate`] accepts (else the reason it does not).
    pub fn new(p: &Program) -> Result<Machine<f64>, Invalid> {
        Machine::zeroed(p)
    }
}

impl<F: Float> Machine<F> {
    /// A zeroed workspace in precision `F`, for a program
    /// [`Program::validate`] accepts (else the reason it does not).
    pub fn zeroed(p: &Program) -> Result<Machine<F>, Invalid> {
        p.validate()?;
        Ok(Machine {
            arrays: p
                .arrays
                .iter()
                .map(|a| vec![vec![F::ZERO; a.width]; a.stages])
                .collect(),
            scalars: vec![F::ZERO; p.scalars.len()],
            executed: Executed::default(),
        })
    }

    /// Run function `f` of `p`, the program this machine was made for, with
    /// `iterations` Newton iterations where the program asks for them.
    pub fn run(&mut self, p: &Program, f: FunctionId, params: &ParamValues, iterations: usize) {
        self.run_observed(p, f, params, iterations, None);
    }

    /// [`Machine::run`], showing every operation to `observer`: what a study
    /// of the rounding needs (which operation of which block loses digits).
    pub fn run_observed(
        &mut self,
        p: &Program,
        f: FunctionId,
        params: &ParamValues,
        iterations: usize,
        observer: Option<&mut dyn Observer<F>>,
    ) {
        let mut run = Run {
            program: p,
            params,
            iterations,
            observer,
            blocks: vec![p.function(f).name.as_str()],
            accs: Vec::new(),
        };
        let mut temps = vec![F::ZERO; 1 + max_temp(&p.function(f).body) as usize];
        self.exec(&mut run, &p.function(f).body, &mut temps, &mut Vec::new());
    }

    fn exec<'p>(
        &mut self,
        run: &mut Run<'p, '_, F>,
        body: &'p [Stmt],
        temps: &mut Vec<F>,
        loops: &mut Vec<(LoopId, usize)>,
    ) -> Flow {
        // The comment just above a loop names it (for the observer).
        let mut heading = "";
        for s in body {
            match s {
                Stmt::Comment(c) => heading = c,
                Stmt::Let(t, op) => {
                    let mut v = self.op(op, run, temps, loops);
                    if let Some(observer) = run.observer.as_deref_mut() {
                        let operands = operands(op, temps);
                        v = observer.op(&run.blocks, op, &operands, v);
                    }
                    if temps.len() <= *t as usize {
                        temps.resize(*t as usize + 1, F::ZERO);
                    }
                    temps[*t as usize] = v;
                }
                Stmt::Store(pl, a) => {
                    let v = atom(*a, temps);
                    let k = stage(pl.stage, loops);
                    self.arrays[pl.array.0][k][col(pl.col, loops)] = v;
                }
                Stmt::SetScalar(sc, a) => self.scalars[sc.0] = atom(*a, temps),
                Stmt::Acc(acc, a) => {
                    if run.accs.len() <= acc.0 {
                        run.accs.resize(acc.0 + 1, F::ZERO);
                    }
                    run.accs[acc.0] = atom(*a, temps);
                }
                Stmt::Accumulate {
                    acc,
                    sub,
                    value,
                    times: None,
                } => {
                    let (x, y) = (run.accs[acc.0], atom(*value, temps));
                    // The observer sees it as the `Add`/`Sub` it is, on (acc, value).
                    let (mut v, op) = if *sub {
                        (x - y, Op::Sub(Atom::Num(0.0), *value))
                    } else {
                        (x + y, Op::Add(Atom::Num(0.0), *value))
                    };
                    self.executed.count(&op);
                    if let Some(observer) = run.observer.as_deref_mut() {
                        v = observer.op(&run.blocks, &op, &[x, y], v);
                    }
                    run.accs[acc.0] = v;
                }
                Stmt::Accumulate {
                    acc,
                    sub,
                    value,
                    times: Some(times),
                } => {
                    let x = run.accs[acc.0];
                    let (y, z) = (atom(*value, temps), atom(*times, temps));
                    // The observer sees the fused `MulAdd` it is, on (value, times, acc).
                    let op = Op::MulAdd {
                        a: *value,
                        b: *times,
                        c: Atom::Num(0.0),
                        negate_product: *sub,
                        negate_addend: false,
                    };
                    let mut v = if *sub {
                        (-y).mul_add(z, x)
                    } else {
                        y.mul_add(z, x)
                    };
                    self.executed.count(&op);
                    if let Some(observer) = run.observer.as_deref_mut() {
                        v = observer.op(&run.blocks, &op, &[y, z, x], v);
                    }
                    run.accs[acc.0] = v;
                }
                Stmt::For {
                    var,
                    start,
                    end,
                    reverse,
                    body,
                } => {
                    let ks: Vec<usize> = if *reverse {
                        (*start..*end).rev().collect()
                    } else {
                        (*start..*end).collect()
                    };
                    run.blocks.push(heading);
                    for k in ks {
                        loops.push((*var, k));
                        let flow = self.exec(run, body, temps, loops);
                        loops.pop();
                        if let Flow::Break = flow {
                            run.blocks.pop();
                            return Flow::Break;
                        }
                    }
                    run.blocks.pop();
                }
                Stmt::Loop {
                    var,
                    start,
                    end,
                    reverse,
                    body,
                } => {
                    let (a, b) = (
                        start.eval(|v| value(v, loops)),
                        end.eval(|v| value(v, loops)),
                    );
                    let xs: Vec<usize> = if *reverse {
                        (a..b).rev().collect()
                    } else {
                        (a..b).collect()
                    };
                    for x in xs {
                        loops.push((*var, x));
                        let flow = self.exec(run, body, temps, loops);
                        loops.pop();
                        if let Flow::Break = flow {
                            return Flow::Break;
                        }
                    }
                }
                Stmt::Repeat { count, body } => {
                    let n = match count {
                        Count::Fixed(n) => *n,
                        Count::Iterations { max } => run.iterations.min(*max),
                    };
                    for _ in 0..n {
                        if let Flow::Break = self.exec(run, body, temps, loops) {
                            break;
                        }
                    }
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    let c = match cond {
                        Cond::Lt(a, b) => atom(*a, temps) < atom(*b, temps),
                        Cond::Le(a, b) => atom(*a, temps) <= atom(*b, temps),
                        Cond::Gt(a, b) => atom(*a, temps) > atom(*b, temps),
                    };
                    let flow = self.exec(run, if c { then } else { otherwise }, temps, loops);
                    if let Flow::Break = flow {
                        return Flow::Break;
                    }
                }
                Stmt::Break => return Flow::Break,
                Stmt::Call(f) => {
                    let callee = run.program.function(*f);
                    let mut inner = vec![F::ZERO; 1 + max_temp(&callee.body) as usize];
                    run.blocks.push(callee.name.as_str());
                    self.exec(run, &callee.body, &mut inner, &mut Vec::new());
                    run.blocks.pop();
                }
                Stmt::Block { comment, body } => {
                    run.blocks.push(comment.as_str());
                    let flow = self.exec(run, body, temps, loops);
                    run.blocks.pop();
                    if let Flow::Break = flow {
                        return Flow::Break;
                    }
                }
            }
        }
        Flow::Next
    }

    fn op(&mut self, op: &Op, run: &Run<F>, temps: &[F], loops: &[(LoopId, usize)]) -> F {
        self.executed.count(op);
        let a = |x: &Atom| atom(*x, temps);
        match op {
            Op::Add(x, y) => a(x) + a(y),
            Op::Sub(x, y) => a(x) - a(y),
            Op::Mul(x, y) => a(x) * a(y),
            Op::Div(x, y) => a(x) / a(y),
            Op::Neg(x) => -a(x),
            Op::Min(x, y) => min(a(x), a(y)),
            Op::Max(x, y) => max(a(x), a(y)),
            Op::Sqrt(x) => a(x).sqrt(),
            Op::MulAdd {
                a: x,
                b: y,
                c: z,
                negate_product,
                negate_addend,
            } => {
                let (x, z) = (a(x), a(z));
                let x = if *negate_product { -x } else { x };
                let z = if *negate_addend { -z } else { z };
                x.mul_add(a(y), z)
            }
            Op::Load(pl) => self.arrays[pl.array.0][stage(pl.stage, loops)][col(pl.col, loops)],
            Op::LoadConst {
                matrix,
                row,
                col: c,
            } => F::from_f64(run.program.consts[matrix.0].rows[col(*row, loops)][col(*c, loops)]),
            Op::LoadParam(pp) => {
                let inner = run.program.params[pp.param.0].shape.inner_len();
                let k = pp.stage.map_or(0, |s| stage(s, loops));
                F::from_f64(run.params[pp.param.0][k * inner + pp.col])
            }
            Op::LoadScalar(s) => self.scalars[s.0],
            Op::LoadAcc(acc) => run.accs[acc.0],
        }
    }
}

/// Sees every operation a [`Machine::run_observed`] runs, and may change
/// its result (a study of mixed precision rounds some results and not
/// others).
pub trait Observer<F> {
    /// `op` ran inside `blocks` (the function's name, then the headings of
    /// the nested blocks and loops, outermost first) on `operands` (none for
    /// a load), giving `result`; the program goes on with the value returned.
    fn op(&mut self, blocks: &[&str], op: &Op, operands: &[F], result: F) -> F;
}

/// What one run needs besides the machine.
struct Run<'p, 'o, F> {
    program: &'p Program,
    params: &'p ParamValues,
    iterations: usize,
    observer: Option<&'o mut dyn Observer<F>>,
    blocks: Vec<&'p str>,
    /// The accumulators, by id (numbered for the whole program).
    accs: Vec<F>,
}

/// The values `op` read from its operands (none for a load).
fn operands<F: Float>(op: &Op, temps: &[F]) -> Vec<F> {
    op_atoms(op).into_iter().map(|a| atom(a, temps)).collect()
}

impl Executed {
    fn count(&mut self, op: &Op) {
        match op {
            Op::Load(_) | Op::LoadParam(_) | Op::LoadScalar(_) | Op::LoadAcc(_) => {}
            Op::Div(..) => self.divisions += 1,
            Op::Sqrt(_) => self.square_roots += 1,
            _ => self.simple += 1,
        }
    }
}

/// `min` as the emitted code writes it: `if a < b { a } else { b }`.
pub fn min<F: Float>(a: F, b: F) -> F {
    if a < b { a } else { b }
}

/// `max` as the emitted code writes it: `if a > b { a } else { b }`.
pub fn max<F: Float>(a: F, b: F) -> F {
    if a > b { a } else { b }
}

fn atom<F: Float>(a: Atom, temps: &[F]) -> F {
    match a {
        Atom::Num(x) => F::from_f64(x),
        Atom::Temp(t) => temps[t as usize],
    }
}

/// The value of loop variable `var`, innermost first.
fn value(var: LoopId, loops: &[(LoopId, usize)]) -> usize {
    loops
        .iter()
        .rev()
        .find(|(v, _)| *v == var)
        .map(|&(_, k)| k)
        .expect("loop variable in scope")
}

fn stage(s: StageIndex, loops: &[(LoopId, usize)]) -> usize {
    match s {
        StageIndex::Fixed(k) => k,
        StageIndex::Loop { var, offset } => (value(var, loops) as isize + offset) as usize,
    }
}

fn col(c: Col, loops: &[(LoopId, usize)]) -> usize {
    c.eval(|v| value(v, loops))
}

fn max_temp(body: &[Stmt]) -> u32 {
    body.iter()
        .map(|s| match s {
            Stmt::Let(t, _) => *t,
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => max_temp(body),
            Stmt::If {
                then, otherwise, ..
            } => max_temp(then).max(max_temp(otherwise)),
            _ => 0,
        })
        .max()
        .unwrap_or(0)
}

/// The parameters of a solve in the order of the program's fields:
/// x0, w, target, the run-time bounds, then per polytope group its
/// coefficients and offsets (stage-major), then the run-time `A` and `B`.
pub fn param_values(problem: &crate::Problem, params: &crate::Params) -> ParamValues {
    let target = if problem.runtime.per_stage_reference {
        params
            .targets
            .iter()
            .flat_map(|t| t.iter().copied())
            .collect()
    } else {
        params.target.as_slice().to_vec()
    };
    let mut out = vec![
        params.x0.as_slice().to_vec(),
        params.w.as_slice().to_vec(),
        target,
    ];
    for &b in &params.bounds {
        out.push(vec![b]);
    }
    for (g, grp) in problem.polytopes.iter().enumerate() {
        let stages = &params.polytopes[g];
        out.push(
            stages
                .iter()
                .flat_map(|st| {
                    (0..grp.rows)
                        .flat_map(move |r| (0..grp.states.len()).map(move |c| st.a[(r, c)]))
                })
                .collect(),
        );
        out.push(stages.iter().flat_map(|st| st.b.iter().copied()).collect());
    }
    // The run-time model: row-major, stage-major when time-varying.
    for list in [&params.a, &params.b] {
        if !list.is_empty() {
            out.push(
                list.iter()
                    .flat_map(|m| m.transpose().iter().copied().collect::<Vec<_>>())
                    .collect(),
            );
        }
    }
    for v in [&params.q, &params.r, &params.qf] {
        if !v.is_empty() {
            out.push(v.as_slice().to_vec());
        }
    }
    out
}
