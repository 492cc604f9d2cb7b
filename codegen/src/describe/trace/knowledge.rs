//! What the fixed point carries from one tracing pass to the next: which
//! elements may be non-zero, and which always hold one number. Loads fold
//! on it; stores record it for the next pass.

use std::collections::HashMap;

use super::Sym;
use crate::describe::ir::ArrayId;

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
    pub(super) fn of(v: Sym) -> Known {
        match v {
            Sym::C(c) => Known::Const(c.to_bits()),
            Sym::T(_) => Known::Var,
        }
    }

    pub(super) fn merge(self, other: Known) -> Known {
        if self == other { self } else { Known::Var }
    }
}

/// What every element is known to hold, from one tracing pass.
pub type Knowledge = HashMap<Element, Known>;
