//! Tracing: the solver algorithm is written once, in `solver.rs`, over
//! symbolic scalars. A [`Sym`] is either a number known when generating
//! (structural zeros, model entries, fixed bounds) or a temporary computed at
//! run time. Every operation folds what it can (`0 * x = 0`, `x + 0 = x`,
//! `1 * x = x`, constants with constants) and shares common subexpressions,
//! so only the operations on structural non-zeros are left.
//!
//! Which array elements can be non-zero is found by iterating to a fixed
//! point: a load from an element that nothing writes a non-zero to is the
//! number 0 (the workspace starts zeroed), and the description is traced again
//! until the set of written elements stops growing (monotone, so it ends).

use std::collections::{HashMap, HashSet};

use super::ir::*;

/// A symbolic scalar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sym {
    /// Known when the solver is generated.
    C(f64),
    /// Computed at run time.
    T(TempId),
}

impl Sym {
    pub const ZERO: Sym = Sym::C(0.0);
    pub const ONE: Sym = Sym::C(1.0);

    pub fn is_zero(self) -> bool {
        matches!(self, Sym::C(c) if c == 0.0)
    }

    fn atom(self) -> Atom {
        match self {
            Sym::C(c) => Atom::Num(c),
            Sym::T(t) => Atom::Temp(t),
        }
    }
}

/// An element of a workspace array at a concrete stage.
pub type Element = (ArrayId, usize, usize);

/// What is known of an element over all writes to it: always the same
/// number, or computed. Elements never written hold 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Known {
    Const(u64),
    Var,
}

impl Known {
    fn of(v: Sym) -> Known {
        match v {
            Sym::C(c) => Known::Const(c.to_bits()),
            Sym::T(_) => Known::Var,
        }
    }

    fn merge(self, other: Known) -> Known {
        if self == other { self } else { Known::Var }
    }
}

/// What every element is known to hold, from one tracing pass.
pub type Knowledge = HashMap<Element, Known>;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Key {
    Add(AtomKey, AtomKey),
    Sub(AtomKey, AtomKey),
    Mul(AtomKey, AtomKey),
    Div(AtomKey, AtomKey),
    Neg(AtomKey),
    Min(AtomKey, AtomKey),
    Max(AtomKey, AtomKey),
    Sqrt(AtomKey),
    Param(ParamPlace),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum AtomKey {
    Num(u64),
    Temp(TempId),
}

fn key(s: Sym) -> AtomKey {
    match s {
        Sym::C(c) => AtomKey::Num(c.to_bits()),
        Sym::T(t) => AtomKey::Temp(t),
    }
}

#[derive(Default)]
struct Frame {
    stmts: Vec<Stmt>,
    pure: HashMap<Key, TempId>,
    loads: HashMap<Place, Sym>,
    scalars: HashMap<ScalarId, TempId>,
}

/// Builds a [`Program`]'s pieces by tracing.
pub struct Tracer {
    pub arrays: Vec<Array>,
    pub scalars: Vec<Scalar>,
    pub params: Vec<Param>,
    next_temp: TempId,
    next_loop: usize,
    next_acc: usize,
    loops: HashMap<LoopId, (usize, usize)>,
    /// The element loops open around what is being traced, outermost first.
    elements: Vec<(LoopId, Bound, Bound)>,
    frames: Vec<Frame>,
    /// What the previous pass found every element to hold.
    known: Knowledge,
    /// What this pass finds.
    pub written: Knowledge,
    /// Arrays written before they are read within every call of the
    /// function that uses them: a load of an element that is always the same
    /// number may be folded to that number.
    scratch: HashSet<ArrayId>,
    /// `t -> s` for temporaries `t = -s`, to fold negations away exactly.
    negated: HashMap<TempId, Sym>,
    /// Functions traced out of line ([`Tracer::out_of_line`]), numbered
    /// from `first_extra`.
    pub extra_functions: Vec<Function>,
    pub first_extra: usize,
}

impl Tracer {
    pub fn new(known: Knowledge) -> Tracer {
        Tracer {
            arrays: Vec::new(),
            scalars: Vec::new(),
            params: Vec::new(),
            next_temp: 0,
            next_loop: 0,
            next_acc: 0,
            loops: HashMap::new(),
            elements: Vec::new(),
            frames: vec![Frame::default()],
            known,
            written: HashMap::new(),
            scratch: HashSet::new(),
            negated: HashMap::new(),
            extra_functions: Vec::new(),
            first_extra: 0,
        }
    }

    /// A workspace array that every function writes before it reads (see `scratch`).
    pub fn scratch_array(&mut self, name: &str, doc: &str, stages: usize, width: usize) -> ArrayId {
        let id = self.array(name, doc, stages, width);
        self.scratch.insert(id);
        id
    }

    fn negation_of(&self, s: Sym) -> Option<Sym> {
        match s {
            Sym::T(t) => self.negated.get(&t).copied(),
            Sym::C(_) => None,
        }
    }

    pub fn array(&mut self, name: &str, doc: &str, stages: usize, width: usize) -> ArrayId {
        self.arrays.push(Array {
            name: name.into(),
            doc: doc.into(),
            stages,
            width,
        });
        ArrayId(self.arrays.len() - 1)
    }

    pub fn scalar(&mut self, name: &str, doc: &str) -> ScalarId {
        self.scalars.push(Scalar {
            name: name.into(),
            doc: doc.into(),
        });
        ScalarId(self.scalars.len() - 1)
    }

    pub fn param(&mut self, kind: ParamKind, name: &str, doc: &str, shape: ParamShape) -> ParamId {
        self.params.push(Param {
            name: name.into(),
            doc: doc.into(),
            shape,
            kind,
        });
        ParamId(self.params.len() - 1)
    }

    fn frame(&mut self) -> &mut Frame {
        self.frames.last_mut().expect("a frame is open")
    }

    fn push(&mut self, s: Stmt) {
        self.frame().stmts.push(s);
    }

    pub fn comment(&mut self, text: impl Into<String>) {
        self.push(Stmt::Comment(text.into()));
    }

    fn fresh(&mut self) -> TempId {
        self.next_temp += 1;
        self.next_temp
    }

    fn emit(&mut self, k: Key, op: Op) -> Sym {
        for f in self.frames.iter().rev() {
            if let Some(&t) = f.pure.get(&k) {
                return Sym::T(t);
            }
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, op));
        self.frame().pure.insert(k, t);
        Sym::T(t)
    }

    // ---- arithmetic with folding -------------------------------------------------

    pub fn add(&mut self, a: Sym, b: Sym) -> Sym {
        // a + (-s) = a - s, exactly
        if let Some(s) = self.negation_of(b) {
            return self.sub(a, s);
        }
        if let Some(s) = self.negation_of(a) {
            return self.sub(b, s);
        }
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x + y),
            (x, y) if y.is_zero() => x,
            (x, y) if x.is_zero() => y,
            _ => self.emit(Key::Add(key(a), key(b)), Op::Add(a.atom(), b.atom())),
        }
    }

    pub fn sub(&mut self, a: Sym, b: Sym) -> Sym {
        // a - (-s) = a + s, exactly
        if let Some(s) = self.negation_of(b) {
            return self.add(a, s);
        }
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x - y),
            (x, y) if y.is_zero() => x,
            (x, y) if x.is_zero() => self.neg(y),
            _ => self.emit(Key::Sub(key(a), key(b)), Op::Sub(a.atom(), b.atom())),
        }
    }

    pub fn mul(&mut self, a: Sym, b: Sym) -> Sym {
        // c * (-s) = (-c) * s, exactly
        match (a, b) {
            (Sym::C(c), x) | (x, Sym::C(c)) if self.negation_of(x).is_some() => {
                let s = self.negation_of(x).expect("checked");
                return self.mul(Sym::C(-c), s);
            }
            _ => {}
        }
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x * y),
            (x, _) | (_, x) if x.is_zero() => Sym::ZERO,
            (Sym::C(c), y) | (y, Sym::C(c)) if c == 1.0 => y,
            (Sym::C(c), y) | (y, Sym::C(c)) if c == -1.0 => self.neg(y),
            _ => self.emit(Key::Mul(key(a), key(b)), Op::Mul(a.atom(), b.atom())),
        }
    }

    pub fn div(&mut self, a: Sym, b: Sym) -> Sym {
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x / y),
            (x, _) if x.is_zero() => Sym::ZERO,
            (x, Sym::C(1.0)) => x,
            _ => self.emit(Key::Div(key(a), key(b)), Op::Div(a.atom(), b.atom())),
        }
    }

    pub fn neg(&mut self, a: Sym) -> Sym {
        if let Some(s) = self.negation_of(a) {
            return s;
        }
        match a {
            Sym::C(x) => Sym::C(-x),
            _ => {
                let r = self.emit(Key::Neg(key(a)), Op::Neg(a.atom()));
                if let Sym::T(t) = r {
                    self.negated.insert(t, a);
                }
                r
            }
        }
    }

    pub fn min(&mut self, a: Sym, b: Sym) -> Sym {
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x.min(y)),
            _ => self.emit(Key::Min(key(a), key(b)), Op::Min(a.atom(), b.atom())),
        }
    }

    pub fn max(&mut self, a: Sym, b: Sym) -> Sym {
        match (a, b) {
            (Sym::C(x), Sym::C(y)) => Sym::C(x.max(y)),
            _ => self.emit(Key::Max(key(a), key(b)), Op::Max(a.atom(), b.atom())),
        }
    }

    pub fn sqrt(&mut self, a: Sym) -> Sym {
        match a {
            Sym::C(x) => Sym::C(x.sqrt()),
            _ => self.emit(Key::Sqrt(key(a)), Op::Sqrt(a.atom())),
        }
    }

    /// `a * b` without folding (for `0 * v`, which is NaN when v is not finite).
    pub fn mul_unfolded(&mut self, a: Sym, b: Sym) -> Sym {
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::Mul(a.atom(), b.atom())));
        Sym::T(t)
    }

    /// `a + b * c`, folded.
    pub fn fma(&mut self, a: Sym, b: Sym, c: Sym) -> Sym {
        let p = self.mul(b, c);
        self.add(a, p)
    }

    /// `sum_i a_i b_i` in order, zeros skipped.
    pub fn dot(&mut self, a: &[Sym], b: &[Sym]) -> Sym {
        let mut acc = Sym::ZERO;
        for (&x, &y) in a.iter().zip(b) {
            acc = self.fma(acc, x, y);
        }
        acc
    }

    // ---- memory ---------------------------------------------------------------

    fn stages_of(&self, s: StageIndex) -> std::ops::Range<usize> {
        match s {
            StageIndex::Fixed(k) => k..k + 1,
            StageIndex::Loop { var, offset } => {
                let (a, b) = self.loops[&var];
                (a as isize + offset) as usize..(b as isize + offset) as usize
            }
        }
    }

    /// Load `array[stage][col]`: the number 0 when nothing writes a non-zero
    /// there, the number c when a scratch element is always written with c.
    pub fn load(&mut self, array: ArrayId, stage: StageIndex, col: usize) -> Sym {
        let place = Place {
            array,
            stage,
            col: Col::fixed(col),
        };
        if let Some(&s) = self.frame().loads.get(&place) {
            return s;
        }
        let mut same: Option<Known> = None;
        let mut uniform = true;
        for k in self.stages_of(stage) {
            // Never written: the workspace starts zeroed.
            let kn = self
                .known
                .get(&(array, k, col))
                .copied()
                .unwrap_or(Known::Const(0));
            match same {
                None => same = Some(kn),
                Some(s) if s != kn => uniform = false,
                _ => {}
            }
        }
        if uniform {
            match same {
                Some(Known::Const(0)) => return Sym::ZERO,
                Some(Known::Const(bits)) if self.scratch.contains(&array) => {
                    return Sym::C(f64::from_bits(bits));
                }
                _ => {}
            }
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::Load(place)));
        self.frame().loads.insert(place, Sym::T(t));
        Sym::T(t)
    }

    /// Store into `array[stage][col]`. A zero is only written where a non-zero
    /// may have been before (the workspace starts zeroed).
    pub fn store(&mut self, array: ArrayId, stage: StageIndex, col: usize, v: Sym) {
        debug_assert!(col < self.arrays[array.0].width, "column within the array");
        let place = Place {
            array,
            stage,
            col: Col::fixed(col),
        };
        let stages = self.stages_of(stage);
        let may_be_nonzero = stages.clone().any(|k| {
            !matches!(
                self.known.get(&(array, k, col)),
                None | Some(Known::Const(0))
            )
        });
        if !v.is_zero() || may_be_nonzero {
            self.push(Stmt::Store(place, v.atom()));
        }
        for k in stages {
            let e = (array, k, col);
            let kn = match self.written.get(&e) {
                Some(&prev) => prev.merge(Known::of(v)),
                None => Known::of(v),
            };
            self.written.insert(e, kn);
        }
        // A fixed stage and a loop stage of the same element may be one place.
        let may_alias = |q: &Place| {
            q.array == array
                && q.col == place.col
                && matches!(
                    (q.stage, stage),
                    (StageIndex::Fixed(_), StageIndex::Loop { .. })
                        | (StageIndex::Loop { .. }, StageIndex::Fixed(_))
                )
        };
        self.frame().loads.retain(|q, _| !may_alias(q));
        self.frame().loads.insert(place, v);
    }

    // ---- element loops (the dense kernels) ---------------------------------------

    /// `for var in start..end` (or reversed) over elements: `f` traces the
    /// body once with the loop variable. Nothing in it is folded by value
    /// (its loads are run-time values), and its stores mark every element
    /// they reach as computed.
    pub fn element_loop(
        &mut self,
        start: Bound,
        end: Bound,
        reverse: bool,
        f: impl FnOnce(&mut Tracer, LoopId),
    ) {
        let var = LoopId(self.next_loop);
        self.next_loop += 1;
        self.elements.push((var, start, end));
        self.open();
        f(self, var);
        let body = self.close();
        self.elements.pop();
        self.push(Stmt::Loop {
            var,
            start,
            end,
            reverse,
            body,
        });
    }

    /// `array[stage][col]` through an index of loop variables: never folded.
    pub fn load_at(&mut self, array: ArrayId, stage: StageIndex, col: Col) -> Sym {
        if let Some(c) = col.as_fixed() {
            return self.load(array, stage, c);
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::Load(Place { array, stage, col })));
        Sym::T(t)
    }

    /// Store through an index of loop variables; every element it reaches
    /// (for every value of the open element loops) is computed from now on.
    pub fn store_at(&mut self, array: ArrayId, stage: StageIndex, col: Col, v: Sym) {
        if let (Some(c), true) = (col.as_fixed(), self.elements.is_empty()) {
            return self.store(array, stage, c, v);
        }
        let place = Place { array, stage, col };
        self.push(Stmt::Store(place, v.atom()));
        let mut cols = Vec::new();
        let loops = self.elements.clone();
        each_value(&loops, &mut Vec::new(), &mut |env| {
            cols.push(col.eval(|var| value_in(env, var)));
        });
        let width = self.arrays[array.0].width;
        for k in self.stages_of(stage) {
            for &c in &cols {
                debug_assert!(c < width, "column within the array");
                self.written.insert((array, k, c), Known::Var);
            }
        }
        // Whatever this scope loaded of the array may have changed.
        self.frame().loads.retain(|q, _| q.array != array);
    }

    // ---- accumulators (the register-blocked kernels) -----------------------------

    /// Declare an accumulator holding `init` (`let mut acc = init;`), in
    /// scope for the rest of the current body.
    pub fn accumulator(&mut self, init: Sym) -> AccId {
        let acc = AccId(self.next_acc);
        self.next_acc += 1;
        self.push(Stmt::Acc(acc, init.atom()));
        acc
    }

    /// `acc += v` (`acc -= v` when `sub`): never folded, so the sum is the
    /// one written (an accumulator only holds run-time values).
    pub fn accumulate(&mut self, acc: AccId, sub: bool, v: Sym) {
        self.push(Stmt::Accumulate {
            acc,
            sub,
            value: v.atom(),
        });
    }

    /// The accumulator's value now (a fresh temporary: it changes).
    pub fn read_acc(&mut self, acc: AccId) -> Sym {
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadAcc(acc)));
        Sym::T(t)
    }

    /// `consts[matrix][row][col]` through indices of loop variables.
    pub fn load_const(&mut self, matrix: ConstId, row: Col, col: Col) -> Sym {
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadConst { matrix, row, col }));
        Sym::T(t)
    }

    pub fn load_param(&mut self, param: ParamId, stage: Option<StageIndex>, col: usize) -> Sym {
        let pp = ParamPlace { param, stage, col };
        self.emit(Key::Param(pp), Op::LoadParam(pp))
    }

    pub fn load_scalar(&mut self, s: ScalarId) -> Sym {
        if let Some(&t) = self.frame().scalars.get(&s) {
            return Sym::T(t);
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadScalar(s)));
        self.frame().scalars.insert(s, t);
        Sym::T(t)
    }

    pub fn set_scalar(&mut self, s: ScalarId, v: Sym) {
        // Writing back the value just read is no change.
        if let (Some(&t), Sym::T(vt)) = (self.frame().scalars.get(&s), v)
            && t == vt
        {
            return;
        }
        self.push(Stmt::SetScalar(s, v.atom()));
        self.frame().scalars.remove(&s);
    }

    // ---- structure ------------------------------------------------------------

    fn open(&mut self) {
        self.frames.push(Frame::default());
    }

    fn close(&mut self) -> Vec<Stmt> {
        let f = self.frames.pop().expect("an open frame");
        // What the inner frame stored may change what the outer one loaded.
        let outer = self.frame();
        outer.loads.clear();
        outer.scalars.clear();
        f.stmts
    }

    /// A scope for temporaries with a heading comment.
    pub fn block<R>(&mut self, comment: impl Into<String>, f: impl FnOnce(&mut Tracer) -> R) -> R {
        self.open();
        let r = f(self);
        let body = self.close();
        if !body.is_empty() {
            self.push(Stmt::Block {
                comment: comment.into(),
                body,
            });
        }
        r
    }

    /// `for k in start..end` (or reversed): `f` traces the body once with the
    /// symbolic stage `k`; an empty range emits nothing, one stage is traced
    /// concretely (no loop).
    pub fn for_stages(
        &mut self,
        comment: impl Into<String>,
        start: usize,
        end: usize,
        reverse: bool,
        mut f: impl FnMut(&mut Tracer, Stage),
    ) {
        if end <= start {
            return;
        }
        let comment = comment.into();
        if end - start == 1 {
            self.block(comment, |t| f(t, Stage::Fixed(start)));
            return;
        }
        let var = LoopId(self.next_loop);
        self.next_loop += 1;
        self.loops.insert(var, (start, end));
        self.open();
        f(
            self,
            Stage::Loop {
                var,
                start,
                end,
                shift: 0,
            },
        );
        let body = self.close();
        self.push(Stmt::Comment(comment));
        self.push(Stmt::For {
            var,
            start,
            end,
            reverse,
            body,
        });
    }

    pub fn repeat(&mut self, count: Count, f: impl FnOnce(&mut Tracer)) {
        self.open();
        f(self);
        let body = self.close();
        self.push(Stmt::Repeat { count, body });
    }

    pub fn if_then(
        &mut self,
        cond: impl FnOnce(&mut Tracer) -> (Sym, CondKind, Sym),
        then: impl FnOnce(&mut Tracer),
        otherwise: impl FnOnce(&mut Tracer),
    ) {
        let (a, k, b) = cond(self);
        let cond = k.with(a.atom(), b.atom());
        self.open();
        then(self);
        let then = self.close();
        self.open();
        otherwise(self);
        let otherwise = self.close();
        self.push(Stmt::If {
            cond,
            then,
            otherwise,
        });
    }

    /// `if !(q > 0) { flag = 0 }` in place (NaN clears it too).
    pub fn clear_unless_positive(&mut self, q: Sym, flag: ScalarId) {
        self.clear_unless(q, CondKind::Gt, Sym::ZERO, flag);
    }

    /// `if !(a op b) { flag = 0 }` in place: a check that only clears a
    /// scalar flag, so what the scope has loaded stays valid (no new scope).
    pub fn clear_unless(&mut self, a: Sym, op: CondKind, b: Sym, flag: ScalarId) {
        self.push(Stmt::If {
            cond: op.with(a.atom(), b.atom()),
            then: Vec::new(),
            otherwise: vec![Stmt::SetScalar(flag, Atom::Num(0.0))],
        });
        self.frame().scalars.remove(&flag);
    }

    pub fn break_loop(&mut self) {
        self.push(Stmt::Break);
    }

    pub fn call(&mut self, f: FunctionId) {
        self.push(Stmt::Call(f));
        let fr = self.frame();
        fr.loads.clear();
        fr.scalars.clear();
    }

    /// Trace `f` as the body of a private function of its own and call it
    /// here: what it computes goes through the workspace, as after any call.
    /// For a compiler, whose time grows faster than a function's length.
    pub fn out_of_line(&mut self, doc: String, f: impl FnOnce(&mut Tracer)) {
        assert!(self.elements.is_empty(), "not inside an element loop");
        let saved = std::mem::replace(&mut self.frames, vec![Frame::default()]);
        f(self);
        let body = self.take_body();
        self.frames = saved;
        let n = self.extra_functions.len();
        self.extra_functions.push(Function {
            name: format!("stage_block_{n}"),
            doc,
            body,
            public: false,
        });
        self.call(FunctionId(self.first_extra + n));
    }

    /// Take the statements traced at the top level so far (a function body).
    pub fn take_body(&mut self) -> Vec<Stmt> {
        assert_eq!(self.frames.len(), 1, "all scopes closed");
        std::mem::take(&mut self.frames[0]).stmts
    }
}

/// The value of `var` in `env`.
fn value_in(env: &[(LoopId, usize)], var: LoopId) -> usize {
    env.iter()
        .rev()
        .find(|(v, _)| *v == var)
        .map(|&(_, x)| x)
        .expect("an index of open element loops only")
}

/// Values of the open element loops, innermost last.
type LoopValues = [(LoopId, usize)];

/// Call `f` with every combination of values of the loops `rest`.
fn each_value(
    rest: &[(LoopId, Bound, Bound)],
    env: &mut Vec<(LoopId, usize)>,
    f: &mut dyn FnMut(&LoopValues),
) {
    let Some(((var, start, end), inner)) = rest.split_first() else {
        f(env);
        return;
    };
    let (a, b) = (
        start.eval(|v| value_in(env, v)),
        end.eval(|v| value_in(env, v)),
    );
    for x in a..b {
        env.push((*var, x));
        each_value(inner, env, f);
        env.pop();
    }
}

/// A comparison operator for [`Tracer::if_then`].
#[derive(Debug, Clone, Copy)]
pub enum CondKind {
    Lt,
    Le,
    Gt,
}

impl CondKind {
    fn with(self, a: Atom, b: Atom) -> Cond {
        match self {
            CondKind::Lt => Cond::Lt(a, b),
            CondKind::Le => Cond::Le(a, b),
            CondKind::Gt => Cond::Gt(a, b),
        }
    }
}

/// The stage a kernel is traced for: one concrete stage, or a loop variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Fixed(usize),
    /// `var + shift` for `var` in `start..end`.
    Loop {
        var: LoopId,
        start: usize,
        end: usize,
        shift: isize,
    },
}

impl Stage {
    /// The stage `offset` away, as an array index.
    pub fn at(self, offset: isize) -> StageIndex {
        match self {
            Stage::Fixed(k) => StageIndex::Fixed((k as isize + offset) as usize),
            Stage::Loop { var, shift, .. } => StageIndex::Loop {
                var,
                offset: shift + offset,
            },
        }
    }

    pub fn here(self) -> StageIndex {
        self.at(0)
    }

    /// The kernel of the stage `by` further on (for fused loops).
    pub fn shifted(self, by: isize) -> Stage {
        match self {
            Stage::Fixed(k) => Stage::Fixed((k as isize + by) as usize),
            Stage::Loop {
                var,
                start,
                end,
                shift,
            } => Stage::Loop {
                var,
                start,
                end,
                shift: shift + by,
            },
        }
    }

    /// Some concrete stage this kernel stands for (all share one pattern).
    pub fn representative(self) -> usize {
        match self {
            Stage::Fixed(k) => k,
            Stage::Loop { start, shift, .. } => (start as isize + shift) as usize,
        }
    }
}
