//! Emitters: print one [`crate::describe::Program`] as source code.

pub mod regs;
pub mod rust;
pub mod c;
