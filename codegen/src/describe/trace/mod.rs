//! Tracing: the solver algorithm is written once, in `solver/`, over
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
//!
//! The pieces, one concept each: [`Sym`] (a symbolic scalar) and its
//! folding arithmetic (`fold`); what the fixed point knows of each element
//! ([`Knowledge`]); the workspace's declarations (`declare`); loads and
//! stores that fold known values (`memory`); the dense kernels' element
//! loops and accumulators (`element_loop`, `accumulator`); the statements'
//! nesting (`control`); and the [`Stage`] a kernel is traced for.

mod accumulator;
mod control;
mod declare;
mod element_loop;
mod fold;
mod knowledge;
mod memory;
mod stage;
mod sym;

use std::collections::{HashMap, HashSet};

pub use control::CondKind;
use fold::Key;
pub use knowledge::{Element, Knowledge, Known};
pub use stage::Stage;
pub use sym::Sym;

use super::ir::*;

/// The statements of one open scope, and what it may reuse: common
/// subexpressions, loaded elements and scalars (forgotten when an inner
/// scope or a call may have changed them).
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
}
