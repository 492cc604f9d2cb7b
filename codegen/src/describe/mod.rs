//! One description of the whole solve, derived from a validated problem:
//! [`describe`] traces the algorithm ([`solver`]) over symbols ([`trace`])
//! into a [`Program`] ([`ir`]) that the emitters print and [`interp`] runs,
//! each after [`Program::validate`] ([`validate`]) accepts it.

pub mod cost;
pub mod fuse;
pub mod interp;
pub mod ir;
pub mod kernel;
pub mod linalg;
pub mod prune;
pub mod schedule;
pub mod solver;
pub mod trace;
pub mod validate;

pub use ir::Program;
pub use solver::{
    DescribeError, Kernels, MAX_PASSES, MIN_KERNEL_WORK, MIN_RICCATI_KERNEL_WORK, Options,
    Singular, describe, describe_unscheduled, describe_with, riccati_on_kernels,
};
pub use validate::Invalid;
