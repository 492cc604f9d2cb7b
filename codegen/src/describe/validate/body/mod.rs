//! The rules inside a function body, checked by one walk over it that keeps
//! what is open at each statement: the loops (`loops`), the temporaries
//! defined so far, the accumulators in scope (`accumulators`), and the
//! places read and written (`places`).

use std::collections::HashSet;

use crate::describe::ir::*;
use crate::describe::prune::{op_atoms, uses};
use crate::describe::validate::Invalid;

mod accumulators;
mod loops;
mod places;

/// An open loop of the walk.
#[derive(Clone, Copy)]
enum Open {
    /// A stage loop: its variable and the stages it runs over.
    Stages {
        var: LoopId,
        first: usize,
        last: usize,
    },
    /// An element loop ([`Stmt::Loop`]): its variable and the largest value
    /// it takes (its bounds may depend on outer element loops).
    Elements {
        var: LoopId,
        max: usize,
    },
    Repeat,
}

/// The walk over one function's body.
pub(super) struct BodyCheck<'a> {
    p: &'a Program,
    function: &'a str,
    /// Whether the function is solve (the only one that may run the
    /// caller's iteration count).
    solve: bool,
    loops: Vec<Open>,
    /// The temporaries defined so far.
    defined: HashSet<TempId>,
    /// The accumulators declared in this function so far.
    declared: HashSet<AccId>,
    /// The accumulators in scope, per open body (innermost last).
    accs: Vec<Vec<AccId>>,
}

impl<'a> BodyCheck<'a> {
    /// The walk over the body of `function` of `p` (`solve` when it is solve).
    pub(super) fn new(p: &'a Program, function: &'a str, solve: bool) -> BodyCheck<'a> {
        BodyCheck {
            p,
            function,
            solve,
            loops: Vec::new(),
            defined: HashSet::new(),
            declared: HashSet::new(),
            accs: Vec::new(),
        }
    }

    fn fail<T>(&self, what: String) -> Result<T, Invalid> {
        Err(Invalid(format!("in `{}`: {what}", self.function)))
    }

    pub(super) fn stmts(&mut self, body: &[Stmt]) -> Result<(), Invalid> {
        self.accs.push(Vec::new());
        let result = body.iter().try_for_each(|s| self.stmt(s));
        self.accs.pop();
        result
    }

    fn stmt(&mut self, s: &Stmt) -> Result<(), Invalid> {
        let mut read = HashSet::new();
        uses(s, &mut read);
        if let Some(t) = read.iter().find(|t| !self.defined.contains(t)) {
            return self.fail(format!("temporary t{t} is read before it is defined"));
        }
        match s {
            Stmt::Comment(_) => {}
            Stmt::Let(t, op) => {
                for a in op_atoms(op) {
                    self.atom(a)?;
                }
                match op {
                    Op::Load(pl) => self.place(pl)?,
                    Op::LoadParam(pp) => self.param(pp)?,
                    Op::LoadScalar(sc) => self.scalar(*sc)?,
                    Op::LoadConst { matrix, row, col } => self.constant(*matrix, *row, *col)?,
                    Op::LoadAcc(acc) => self.acc_in_scope(*acc)?,
                    _ => {}
                }
                self.defined.insert(*t);
            }
            Stmt::Acc(acc, a) => {
                self.atom(*a)?;
                self.declare_acc(*acc)?;
            }
            Stmt::Accumulate {
                acc, value, times, ..
            } => {
                self.atom(*value)?;
                if let Some(times) = times {
                    self.atom(*times)?;
                }
                self.acc_in_scope(*acc)?;
            }
            Stmt::Store(pl, a) => {
                self.place(pl)?;
                self.atom(*a)?;
            }
            Stmt::SetScalar(sc, a) => {
                self.scalar(*sc)?;
                self.atom(*a)?;
            }
            Stmt::For {
                var,
                start,
                end,
                body,
                ..
            } => self.stage_loop(*var, *start, *end, body)?,
            Stmt::Loop { var, end, body, .. } => self.element_loop(*var, *end, body)?,
            Stmt::Repeat { count, body } => self.repeat(*count, body)?,
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let (Cond::Lt(a, b) | Cond::Le(a, b) | Cond::Gt(a, b)) = cond;
                self.atom(*a)?;
                self.atom(*b)?;
                self.stmts(then)?;
                self.stmts(otherwise)?;
            }
            Stmt::Break => self.break_loop()?,
            Stmt::Call(_) => {} // checked by check_calls
            Stmt::Block { body, .. } => self.stmts(body)?,
        }
        Ok(())
    }

    fn nested(&mut self, open: Open, body: &[Stmt]) -> Result<(), Invalid> {
        self.loops.push(open);
        let result = self.stmts(body);
        self.loops.pop();
        result
    }
}
