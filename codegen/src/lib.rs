//! fastmpc-codegen: from a TOML problem spec to a specialised Fast MPC solver.
//!
//! The pipeline: [`spec`] (the file) -> [`lower`] (validated [`Problem`]) ->
//! the solver description -> emitters. [`reference`] is the clear, run-time
//! sized solver every generated one must match.

pub mod builder;
#[cfg(feature = "clarabel")]
pub mod clarabel_qp;
pub mod describe;
pub mod emit;
pub mod error;
pub mod lower;
pub mod model;
pub mod params;
pub mod problem;
pub mod reference;
pub mod spec;

pub use error::{Error, SpecError};
pub use lower::{load, parse};
pub use params::{Params, PolytopeStage, StructuredQp};
pub use problem::{Problem, Settings};
pub mod export;
pub mod params_file;
pub mod target;
pub use builder::Builder;

/// What the unit tests share.
#[cfg(test)]
pub(crate) mod test_models {
    use crate::Problem;

    /// A model shipped in `generated/models/`; panics when it does not load.
    pub fn model(name: &str) -> Problem {
        crate::load(format!(
            "{}/../generated/models/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("shipped model loads")
    }
}
