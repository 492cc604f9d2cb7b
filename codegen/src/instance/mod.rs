//! Run-time instances of a validated problem: the parameters of one solve
//! ([`params`]) and their JSON file ([`params_file`]), the target state of
//! eq. 10 ([`target`]), the flat QP for other solvers ([`export`]) and
//! Clarabel on it ([`clarabel_qp`], feature `clarabel`).

#[cfg(feature = "clarabel")]
pub mod clarabel_qp;
pub mod export;
pub mod params;
pub mod params_file;
pub mod target;

pub use params::{Params, PolytopeStage, StructuredQp};
