//! The stage a kernel is traced for, concrete or symbolic: one trace of a
//! kernel serves every stage of a loop, shifted for fused loops.

use crate::describe::ir::{LoopId, StageIndex};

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
