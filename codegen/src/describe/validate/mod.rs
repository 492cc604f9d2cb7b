//! The rules every consumer of a [`Program`] relies on, checked in one
//! place: [`Program::validate`]. The interpreter ([`super::interp::Machine::new`]),
//! the Rust emitter and the C emitter each call it before they read a
//! program, so a program one of them would read differently from the others
//! (a `Break` inside a stage loop leaves the enclosing `Repeat` in the
//! interpreter but only the `for` in Rust and C) is refused by all three.
//! `describe` produces only valid programs; the pipeline checks that too.
//!
//! The rules:
//! - every id (array, scalar, parameter, function, loop) is in range, and
//!   every element read or written lies inside its array or parameter for
//!   every stage its loop runs over;
//! - a stage index `k + offset` names the innermost enclosing stage loop
//!   (the Rust emitter calls every stage loop variable `k`);
//! - a `Break` is inside a `Repeat`, with no stage loop in between;
//! - the caller's iteration count (`Count::Iterations`, capped at the
//!   program's `max_iterations`) is used only by the solve function itself;
//! - every temporary is defined before it is read, in the same function;
//! - every accumulator is declared once in its function, and read or
//!   updated only after its declaration in the body that declares it (its
//!   nested bodies included), which is where a Rust or C local is in scope;
//! - calls go to other functions than solve, and never in a cycle;
//! - names are identifiers, distinct where they share a namespace;
//! - every number is finite, every array, parameter and constant matrix
//!   non-empty and rectangular, and `TARGET_MATRIX` is `NX x (NX + NY)`.
//!
//! The whole-program rules are checked table by table (`names`, `tables`,
//! `calls`); the rules inside function bodies by one walk over each body
//! (`body`).

mod body;
mod calls;
mod names;
mod tables;

use super::ir::*;
use body::BodyCheck;

/// Why a [`Program`] is not one every consumer reads the same way.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid solver description: {0}")]
pub struct Invalid(pub String);

impl From<Invalid> for crate::Error {
    fn from(e: Invalid) -> crate::Error {
        crate::Error::Internal(e.to_string())
    }
}

impl Program {
    /// Check the rules of the module docs.
    pub fn validate(&self) -> Result<(), Invalid> {
        // Layout and calls first: the names check counts flops (api::constants),
        // which follows the layout's functions and their calls.
        self.check_layout()?;
        self.check_calls()?;
        self.check_names()?;
        self.check_sizes()?;
        for (i, f) in self.functions.iter().enumerate() {
            BodyCheck::new(self, &f.name, FunctionId(i) == self.layout.solve).stmts(&f.body)?;
        }
        Ok(())
    }
}

fn invalid(message: String) -> Result<(), Invalid> {
    Err(Invalid(message))
}
