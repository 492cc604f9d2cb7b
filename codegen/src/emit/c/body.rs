//! The kernel bodies of the C folder: each function of the [`Program`]
//! printed as C statements, one C operation per IR operation (so with
//! `-ffp-contract=off` the C computes bit for bit what the Rust does).

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use super::{CReal, c_name, c_real, comment_text, internal};
use crate::describe::ir::*;
use crate::describe::prune::uses;
use crate::error::Error;

/// State of printing one function body.
struct Body<'a> {
    p: &'a Program,
    prefix: &'a str,
    out: String,
    /// Temporaries declared at the top of the function (used outside the
    /// scope that defines them, or defined more than once).
    hoisted: HashSet<TempId>,
    /// Counter for the names of `Repeat` loop counters.
    repeats: usize,
}

/// A function body of `p` at one level of indentation, its symbols named
/// with `prefix` (only the solve function uses the caller's `iterations`:
/// [`Program::validate`]).
pub(super) fn function_body(p: &Program, prefix: &str, body: &[Stmt]) -> Result<String, Error> {
    let mut b = Body {
        p,
        prefix,
        out: String::new(),
        hoisted: hoisted_temps(body),
        repeats: 0,
    };
    let mut hoisted: Vec<TempId> = b.hoisted.iter().copied().collect();
    hoisted.sort_unstable();
    for t in hoisted {
        let real = CReal::of(p.precision);
        b.line(1, &format!("{} t{t} = 0.0{};", real.ty, real.suffix));
    }
    let (reads_params, reads_ws) = reads(body);
    if !reads_params {
        b.line(1, "(void)p;");
    }
    if !reads_ws {
        b.line(1, "(void)ws;");
    }
    b.stmts(body, 1)?;
    Ok(b.out)
}

impl Body<'_> {
    fn line(&mut self, level: usize, text: &str) {
        for _ in 0..level {
            self.out.push_str("    ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn stmts(&mut self, body: &[Stmt], level: usize) -> Result<(), Error> {
        for s in body {
            self.stmt(s, level)?;
        }
        Ok(())
    }

    fn atom(&self, a: Atom) -> Result<String, Error> {
        match a {
            Atom::Num(x) => c_real(x, self.p.precision),
            Atom::Temp(t) => Ok(format!("t{t}")),
        }
    }

    /// `a`, or `-a` (exact) when `negate`.
    fn signed(&self, a: Atom, negate: bool) -> Result<String, Error> {
        match (a, negate) {
            (_, false) => self.atom(a),
            (Atom::Num(x), true) => self.atom(Atom::Num(-x)),
            (Atom::Temp(t), true) => Ok(format!("-t{t}")),
        }
    }

    fn stage(&self, s: StageIndex) -> String {
        match s {
            StageIndex::Fixed(k) => k.to_string(),
            StageIndex::Loop { var, offset } => match offset {
                0 => format!("k{}", var.0),
                o if o > 0 => format!("k{} + {o}", var.0),
                o => format!("k{} - {}", var.0, o.unsigned_abs()),
            },
        }
    }

    fn place(&self, pl: &Place) -> String {
        format!(
            "ws->{}[{}][{}]",
            c_name(&self.p.arrays[pl.array.0].name),
            self.stage(pl.stage),
            pl.col.expr()
        )
    }

    fn param(&self, pp: &ParamPlace) -> Result<String, Error> {
        let par = &self.p.params[pp.param.0];
        let name = c_name(&par.name);
        Ok(match &par.shape {
            ParamShape::Scalar => format!("p->{name}"),
            ParamShape::Vector(_) => format!("p->{name}[{}]", pp.col),
            ParamShape::Staged { dims, .. } => {
                let stage = pp
                    .stage
                    .ok_or_else(|| internal(format!("staged `{name}` read without a stage")))?;
                let mut text = format!("p->{name}[{}]", self.stage(stage));
                let mut rest = pp.col;
                for i in 0..dims.len() {
                    let inner: usize = dims[i + 1..].iter().product();
                    let _ = write!(text, "[{}]", rest / inner);
                    rest %= inner;
                }
                text
            }
        })
    }

    fn op(&self, op: &Op) -> Result<String, Error> {
        let a = |x: &Atom| self.atom(*x);
        Ok(match op {
            Op::Add(x, y) => format!("{} + {}", a(x)?, a(y)?),
            Op::Sub(x, y) => format!("{} - {}", a(x)?, a(y)?),
            Op::Mul(x, y) => format!("{} * {}", a(x)?, a(y)?),
            Op::Div(x, y) => format!("{} / {}", a(x)?, a(y)?),
            Op::Neg(x) => format!("-{}", a(x)?),
            // Exactly the Rust emitter's `if a < b { a } else { b }` (NaN and
            // signed zeros included), not fmin.
            Op::Min(x, y) => {
                let (x, y) = (a(x)?, a(y)?);
                format!("{x} < {y} ? {x} : {y}")
            }
            Op::Max(x, y) => {
                let (x, y) = (a(x)?, a(y)?);
                format!("{x} > {y} ? {x} : {y}")
            }
            Op::Sqrt(x) => format!("{}({})", CReal::of(self.p.precision).sqrt, a(x)?),
            Op::MulAdd {
                a: x,
                b: y,
                c: z,
                negate_product,
                negate_addend,
            } => format!(
                "{}({}, {}, {})",
                CReal::of(self.p.precision).fma,
                self.signed(*x, *negate_product)?,
                a(y)?,
                self.signed(*z, *negate_addend)?
            ),
            Op::Load(pl) => self.place(pl),
            Op::LoadParam(pp) => self.param(pp)?,
            Op::LoadScalar(s) => format!("ws->{}", c_name(&self.p.scalars[s.0].name)),
            Op::LoadAcc(acc) => acc.name(),
            Op::LoadConst { matrix, row, col } => format!(
                "{}_{}[{}][{}]",
                self.prefix,
                self.p.consts[matrix.0].name,
                row.expr(),
                col.expr()
            ),
        })
    }

    fn cond(&self, c: &Cond) -> Result<String, Error> {
        Ok(match c {
            Cond::Lt(a, b) => format!("{} < {}", self.atom(*a)?, self.atom(*b)?),
            Cond::Le(a, b) => format!("{} <= {}", self.atom(*a)?, self.atom(*b)?),
            Cond::Gt(a, b) => format!("{} > {}", self.atom(*a)?, self.atom(*b)?),
        })
    }

    fn stmt(&mut self, s: &Stmt, level: usize) -> Result<(), Error> {
        match s {
            Stmt::Comment(c) => self.line(level, &format!("/* {} */", comment_text(c))),
            Stmt::Let(t, op) => {
                let e = self.op(op)?;
                if self.hoisted.contains(t) {
                    self.line(level, &format!("t{t} = {e};"));
                } else {
                    let ty = CReal::of(self.p.precision).ty;
                    self.line(level, &format!("const {ty} t{t} = {e};"));
                }
            }
            Stmt::Store(pl, a) => {
                let text = format!("{} = {};", self.place(pl), self.atom(*a)?);
                self.line(level, &text);
            }
            Stmt::SetScalar(sc, a) => {
                let text = format!(
                    "ws->{} = {};",
                    c_name(&self.p.scalars[sc.0].name),
                    self.atom(*a)?
                );
                self.line(level, &text);
            }
            Stmt::Acc(acc, a) => {
                let ty = CReal::of(self.p.precision).ty;
                let text = format!("{ty} {} = {};", acc.name(), self.atom(*a)?);
                self.line(level, &text);
            }
            Stmt::Accumulate {
                acc,
                sub,
                value,
                times: None,
            } => {
                let o = if *sub { "-=" } else { "+=" };
                let text = format!("{} {o} {};", acc.name(), self.atom(*value)?);
                self.line(level, &text);
            }
            Stmt::Accumulate {
                acc,
                sub,
                value,
                times: Some(times),
            } => {
                let (name, fma) = (acc.name(), CReal::of(self.p.precision).fma);
                let (x, y) = (self.signed(*value, *sub)?, self.atom(*times)?);
                self.line(level, &format!("{name} = {fma}({x}, {y}, {name});"));
            }
            Stmt::For {
                var,
                start,
                end,
                reverse,
                body,
            } => {
                let k = format!("k{}", var.0);
                let head = if *reverse {
                    format!("for (int {k} = {}; {k} >= {start}; --{k}) {{", end - 1)
                } else {
                    format!("for (int {k} = {start}; {k} < {end}; ++{k}) {{")
                };
                self.line(level, &head);
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
            Stmt::Loop {
                var,
                start,
                end,
                reverse,
                body,
            } => {
                let i = var.name();
                let (a, b) = (start.expr(), end.expr());
                let head = if *reverse {
                    format!("for (int {i} = {b} - 1; {i} >= {a}; --{i}) {{")
                } else {
                    format!("for (int {i} = {a}; {i} < {b}; ++{i}) {{")
                };
                self.line(level, &head);
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
            Stmt::Repeat { count, body } => {
                let n = format!("n{}", self.repeats);
                self.repeats += 1;
                let bound = match count {
                    Count::Fixed(c) => format!("{c}u"),
                    Count::Iterations { max } => {
                        format!("(iterations < {max}u ? iterations : {max}u)")
                    }
                };
                self.line(
                    level,
                    &format!("for (unsigned int {n} = 0u; {n} < {bound}; ++{n}) {{"),
                );
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let c = self.cond(cond)?;
                self.line(level, &format!("if ({c}) {{"));
                self.stmts(then, level + 1)?;
                if !otherwise.is_empty() {
                    self.line(level, "} else {");
                    self.stmts(otherwise, level + 1)?;
                }
                self.line(level, "}");
            }
            Stmt::Break => self.line(level, "break;"),
            Stmt::Call(f) => {
                let name = &self.p.function(*f).name;
                let text = format!("{}_{name}(ws, p);", self.prefix);
                self.line(level, &text);
            }
            Stmt::Block { comment, body } => {
                self.line(level, &format!("/* {} */", comment_text(comment)));
                self.line(level, "{");
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
        }
        Ok(())
    }
}

/// Whether a body reads the params and whether it touches the workspace.
fn reads(body: &[Stmt]) -> (bool, bool) {
    let (mut params, mut ws) = (false, false);
    walk(body, &mut |s| match s {
        Stmt::Let(_, Op::LoadParam(_)) => params = true,
        Stmt::Let(_, Op::Load(_) | Op::LoadScalar(_)) | Stmt::Store(..) | Stmt::SetScalar(..) => {
            ws = true
        }
        Stmt::Call(_) => {
            params = true;
            ws = true;
        }
        _ => {}
    });
    (params, ws)
}

/// Temporaries that C block scoping cannot hold as `const` locals where they
/// are defined: read where no enclosing scope has defined them yet, or
/// defined more than once. The interpreter's temporaries live for the whole
/// function, so declaring these at the top keeps its meaning.
fn hoisted_temps(body: &[Stmt]) -> HashSet<TempId> {
    struct Scopes {
        open: Vec<HashSet<TempId>>,
        defined: HashMap<TempId, usize>,
        hoisted: HashSet<TempId>,
    }
    impl Scopes {
        fn walk(&mut self, body: &[Stmt]) {
            self.open.push(HashSet::new());
            for s in body {
                let mut read = HashSet::new();
                uses(s, &mut read);
                for t in read {
                    if !self.open.iter().any(|scope| scope.contains(&t)) {
                        self.hoisted.insert(t);
                    }
                }
                match s {
                    Stmt::Let(t, _) => {
                        *self.defined.entry(*t).or_default() += 1;
                        self.open.last_mut().expect("a scope").insert(*t);
                    }
                    Stmt::For { body, .. }
                    | Stmt::Loop { body, .. }
                    | Stmt::Repeat { body, .. }
                    | Stmt::Block { body, .. } => self.walk(body),
                    Stmt::If {
                        then, otherwise, ..
                    } => {
                        self.walk(then);
                        self.walk(otherwise);
                    }
                    _ => {}
                }
            }
            self.open.pop();
        }
    }
    let mut scopes = Scopes {
        open: Vec::new(),
        defined: HashMap::new(),
        hoisted: HashSet::new(),
    };
    scopes.walk(body);
    let mut hoisted = scopes.hoisted;
    hoisted.extend(
        scopes
            .defined
            .iter()
            .filter(|&(_, &n)| n > 1)
            .map(|(&t, _)| t),
    );
    hoisted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_temp_read_outside_its_scope_is_hoisted() {
        let inner = Stmt::Block {
            comment: "inner".into(),
            body: vec![Stmt::Let(1, Op::Add(Atom::Num(1.0), Atom::Num(2.0)))],
        };
        let read = Stmt::Let(2, Op::Neg(Atom::Temp(1)));
        let local = Stmt::Let(3, Op::Neg(Atom::Temp(2)));
        let hoisted = hoisted_temps(&[inner, read, local]);
        assert_eq!(hoisted, HashSet::from([1]));
    }
}
