//! Loops: a stage loop is non-empty and not inside itself, an element loop
//! runs over values its bounds allow, the caller's iteration count is the
//! solve function's only, and a `Break` leaves a `Repeat` (no stage or
//! element loop in between, which Rust and C would leave instead).

use super::{BodyCheck, Open};
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

impl BodyCheck<'_> {
    /// `for k in start..end`: the walk into its body.
    pub(super) fn stage_loop(
        &mut self,
        var: LoopId,
        start: usize,
        end: usize,
        body: &[Stmt],
    ) -> Result<(), Invalid> {
        if start >= end {
            return self.fail(format!("the stage loop over {start}..{end} is empty"));
        }
        let open = self
            .loops
            .iter()
            .any(|o| matches!(o, Open::Stages { var: v, .. } if *v == var));
        if open {
            return self.fail(format!("stage loop k{} inside itself", var.0));
        }
        self.nested(
            Open::Stages {
                var,
                first: start,
                last: end - 1,
            },
            body,
        )
    }

    /// An element loop ([`Stmt::Loop`]): the walk into its body.
    pub(super) fn element_loop(
        &mut self,
        var: LoopId,
        end: Bound,
        body: &[Stmt],
    ) -> Result<(), Invalid> {
        let open = self.loops.iter().any(
            |o| matches!(o, Open::Elements { var: v, .. } | Open::Stages { var: v, .. } if *v == var),
        );
        if open {
            return self.fail(format!("element loop i{} inside itself", var.0));
        }
        // The largest end over the outer loops' values; an empty
        // loop (end 0) runs nothing, so any body is harmless.
        let end = match end {
            Bound::Fixed(n) => n,
            Bound::Var { var: v, offset } => self.max_of(v)? + offset,
        };
        if end > 0 {
            self.nested(Open::Elements { var, max: end - 1 }, body)?;
        }
        Ok(())
    }

    /// A `Repeat`: an iteration count only in solve, capped at the
    /// program's `max_iterations`.
    pub(super) fn repeat(&mut self, count: Count, body: &[Stmt]) -> Result<(), Invalid> {
        if let Count::Iterations { max } = count {
            if !self.solve {
                return self
                    .fail("only the solve function may run the caller's iteration count".into());
            }
            if max != self.p.max_iterations {
                return self.fail(format!(
                    "an iteration loop capped at {max}, not at MAX_ITERATIONS = {}",
                    self.p.max_iterations
                ));
            }
        }
        self.nested(Open::Repeat, body)
    }

    /// A `Break`: directly inside a `Repeat`.
    pub(super) fn break_loop(&self) -> Result<(), Invalid> {
        match self.loops.last() {
            Some(Open::Repeat) => Ok(()),
            Some(Open::Stages { .. } | Open::Elements { .. }) => self.fail(
                "a Break inside a stage or element loop (it would leave the loop in Rust and C, \
                 the Repeat in the interpreter)"
                    .into(),
            ),
            None => self.fail("a Break outside any Repeat".into()),
        }
    }

    /// The innermost open stage loop: its variable, first and last stage.
    pub(super) fn innermost_stage_loop(&self) -> Option<(LoopId, usize, usize)> {
        self.loops.iter().rev().find_map(|o| match *o {
            Open::Stages { var, first, last } => Some((var, first, last)),
            Open::Repeat | Open::Elements { .. } => None,
        })
    }

    /// The largest value of the open element loop variable `var`.
    pub(super) fn max_of(&self, var: LoopId) -> Result<usize, Invalid> {
        let max = self.loops.iter().rev().find_map(|o| match *o {
            Open::Elements { var: v, max } if v == var => Some(max),
            _ => None,
        });
        match max {
            Some(m) => Ok(m),
            None => self.fail(format!(
                "index variable i{} is not an open element loop",
                var.0
            )),
        }
    }
}
