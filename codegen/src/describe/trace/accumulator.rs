//! Accumulators for the register-blocked kernels: a running sum kept in a
//! local, never folded, so the sum computed is the one written.

use super::{Sym, Tracer};
use crate::describe::ir::*;

impl Tracer {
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
            times: None,
        });
    }

    /// The accumulator's value now (a fresh temporary: it changes).
    pub fn read_acc(&mut self, acc: AccId) -> Sym {
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadAcc(acc)));
        Sym::T(t)
    }
}
