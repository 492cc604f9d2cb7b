//! Fused multiply-adds, `[solver] fma = true`: a product used once, by an
//! addition, a subtraction or an accumulation, becomes one
//! [`Op::MulAdd`] (or an [`Stmt::Accumulate`] with `times`), rounded once.
//!
//! The pass rewrites the one description every emitter and the interpreter
//! read, so C (`fma`/`fmaf`), Rust (`libm::fma`/`fmaf`) and the interpreter
//! (`mul_add`) fuse the same operations and round them alike: IEEE 754
//! defines the fused operation's result exactly, with or without an FMA
//! instruction. Which pairs fuse, in `p * q + r`:
//! - `x + p q` and `p q + x` become `fma(p, q, x)` (the product on the
//!   right fuses when both are products);
//! - `x - p q` becomes `fma(-p, q, x)` and `p q - x` becomes `fma(p, q, -x)`
//!   (negation is exact; a constant operand takes the sign);
//! - `acc += p q` and `acc -= p q` become `acc = fma(±p, q, acc)`.
//!
//! Only a product defined once, used once, and visible where it is used
//! (defined earlier in the same statement list or one enclosing it) fuses,
//! so the multiplication moves to its one use and reads the same operands.

use std::collections::HashMap;

use super::ir::*;
use super::prune::stmt_atoms;

/// Fuse `program`'s products into their single uses, then drop the
/// products nothing reads any more.
pub fn fuse(program: &mut Program) {
    for function in &mut program.functions {
        let mut census = Census::default();
        census.count(&function.body);
        fuse_body(&mut function.body, &HashMap::new(), &census);
    }
    super::prune::prune(program);
}

/// How often each temporary is defined and read in one function.
#[derive(Default)]
struct Census {
    definitions: HashMap<TempId, usize>,
    reads: HashMap<TempId, usize>,
}

impl Census {
    fn count(&mut self, body: &[Stmt]) {
        walk(body, &mut |s| {
            if let Stmt::Let(t, _) = s {
                *self.definitions.entry(*t).or_default() += 1;
            }
            for a in stmt_atoms(s) {
                if let Atom::Temp(t) = a {
                    *self.reads.entry(t).or_default() += 1;
                }
            }
        });
    }

    fn once(&self, t: TempId) -> bool {
        self.definitions.get(&t) == Some(&1) && self.reads.get(&t) == Some(&1)
    }

    /// An operand whose value cannot change between the product and its use.
    fn steady(&self, a: Atom) -> bool {
        match a {
            Atom::Num(_) => true,
            Atom::Temp(t) => self.definitions.get(&t) == Some(&1),
        }
    }
}

/// The products defined so far in the enclosing statement lists.
type Products = HashMap<TempId, (Atom, Atom)>;

fn fuse_body(body: &mut [Stmt], outer: &Products, census: &Census) {
    let mut products = outer.clone();
    for s in body.iter_mut() {
        let take = |a: Atom, products: &Products| match a {
            Atom::Temp(t) if census.once(t) => products.get(&t).copied(),
            _ => None,
        };
        match s {
            Stmt::Let(t, Op::Mul(p, q)) if census.steady(*p) && census.steady(*q) => {
                products.insert(*t, (*p, *q));
            }
            Stmt::Let(_, op) => {
                if let Some((x, y, sub)) = sum_parts(op) {
                    if let Some((p, q)) = take(y, &products) {
                        *op = mul_add(p, q, x, sub, false);
                    } else if let Some((p, q)) = take(x, &products) {
                        *op = mul_add(p, q, y, false, sub);
                    }
                }
            }
            Stmt::Accumulate {
                value,
                sub,
                times: times @ None,
                ..
            } => {
                if let Some((p, q)) = take(*value, &products) {
                    let (p, q, negate) = signed_product(p, q, *sub);
                    *sub = negate;
                    *value = p;
                    *times = Some(q);
                }
            }
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => fuse_body(body, &products, census),
            Stmt::If {
                then, otherwise, ..
            } => {
                fuse_body(then, &products, census);
                fuse_body(otherwise, &products, census);
            }
            _ => {}
        }
    }
}

/// `x + y` as `(x, y, false)`, `x - y` as `(x, y, true)`; other ops `None`.
fn sum_parts(op: &Op) -> Option<(Atom, Atom, bool)> {
    match *op {
        Op::Add(x, y) => Some((x, y, false)),
        Op::Sub(x, y) => Some((x, y, true)),
        _ => None,
    }
}

/// `(±p) q + (±c)`, a constant taking the product's sign where there is one.
fn mul_add(p: Atom, q: Atom, c: Atom, negate_product: bool, negate_addend: bool) -> Op {
    let (a, b, negate_product) = signed_product(p, q, negate_product);
    let (c, negate_addend) = match (c, negate_addend) {
        (Atom::Num(x), true) => (Atom::Num(-x), false),
        other => other,
    };
    Op::MulAdd {
        a,
        b,
        c,
        negate_product,
        negate_addend,
    }
}

/// `(p, q, negate)` with the sign moved into a constant factor where there
/// is one (`-(p q) = (-p) q`, exactly).
fn signed_product(p: Atom, q: Atom, negate: bool) -> (Atom, Atom, bool) {
    match (p, q, negate) {
        (Atom::Num(x), q, true) => (Atom::Num(-x), q, false),
        (p, Atom::Num(y), true) => (Atom::Num(-y), p, false),
        other => other,
    }
}
