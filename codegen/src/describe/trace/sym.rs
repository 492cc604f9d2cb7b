//! The value the solver algorithm computes with while it is traced: a
//! number known when generating, or a run-time temporary. Folding keys on
//! this distinction.

use crate::describe::ir::{Atom, TempId};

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

    pub(super) fn atom(self) -> Atom {
        match self {
            Sym::C(c) => Atom::Num(c),
            Sym::T(t) => Atom::Temp(t),
        }
    }
}
