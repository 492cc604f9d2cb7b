//! Arithmetic over [`Sym`]: constants fold, identities (`0 * x`, `x + 0`,
//! `1 * x`, `-(-x)`) vanish, and an operation already traced in an open
//! scope is reused, so only the operations on structural non-zeros are left.

use super::{Sym, Tracer};
use crate::describe::ir::*;

/// An operation as a common-subexpression key (numbers by their bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Key {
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
pub(super) enum AtomKey {
    Num(u64),
    Temp(TempId),
}

fn key(s: Sym) -> AtomKey {
    match s {
        Sym::C(c) => AtomKey::Num(c.to_bits()),
        Sym::T(t) => AtomKey::Temp(t),
    }
}

impl Tracer {
    fn negation_of(&self, s: Sym) -> Option<Sym> {
        match s {
            Sym::T(t) => self.negated.get(&t).copied(),
            Sym::C(_) => None,
        }
    }

    pub(super) fn emit(&mut self, k: Key, op: Op) -> Sym {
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
}
