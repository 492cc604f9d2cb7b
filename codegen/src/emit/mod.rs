//! Emitters: print one [`crate::describe::Program`] as source code.

pub mod api;
pub mod c;
pub mod folder;
pub mod regs;
pub mod rust;
