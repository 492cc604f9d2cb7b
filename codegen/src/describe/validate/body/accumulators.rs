//! Accumulators are Rust and C locals: declared once per function, and used
//! only after the declaration in the body that declares it (its nested
//! bodies included), where the local is in scope.

use super::BodyCheck;
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

impl BodyCheck<'_> {
    /// Declare `acc` in the innermost open body.
    pub(super) fn declare_acc(&mut self, acc: AccId) -> Result<(), Invalid> {
        if !self.declared.insert(acc) {
            return self.fail(format!("accumulator acc{} is declared twice", acc.0));
        }
        self.accs.last_mut().expect("an open body").push(acc);
        Ok(())
    }

    /// `acc` is declared in an open body, before this point.
    pub(super) fn acc_in_scope(&self, acc: AccId) -> Result<(), Invalid> {
        if self.accs.iter().any(|scope| scope.contains(&acc)) {
            return Ok(());
        }
        self.fail(format!(
            "accumulator acc{} is used outside the body that declares it, or before",
            acc.0
        ))
    }
}
