//! fastmpc-codegen: from a TOML problem spec to a specialised Fast MPC solver.
//!
//! The modules, by what they are:
//!
//! - [`algorithm`]: the method's constants and rules (margins, the pivot
//!   rule, the status codes) and the enums a generated solver exposes;
//! - [`spec`]: the spec file and its validation into a [`Problem`];
//! - [`describe`]: the one description of the solve (a [`describe::Program`])
//!   that every emitter prints and its interpreter runs;
//! - [`emit`]: the Rust and C emitters;
//! - [`pipeline`]: spec -> Problem -> Program -> sources, the one path the
//!   build-script [`Builder`], the `fastmpc-codegen` CLI, the bench and the
//!   tests call;
//! - [`instance`]: run-time instances of a problem (parameters, their JSON
//!   file, the eq. 10 target, the flat QP, Clarabel on it);
//! - [`reference`][mod@reference]: the clear, run-time sized solver every
//!   generated one must match;
//! - [`error`]: the error kinds.

pub mod algorithm;
pub mod builder;
pub mod describe;
pub mod emit;
pub mod error;
pub mod instance;
pub mod pipeline;
pub mod reference;
pub mod spec;

pub use algorithm::{Factorization, Precision, StatusCode};
pub use builder::Builder;
pub use describe::{Kernels, Options};
pub use error::{Error, ParamsError, SingularError, SpecError};
pub use instance::{Params, PolytopeStage, StructuredQp};
pub use pipeline::{Accepted, load, load_problem, parse, parse_problem};
pub use spec::{Problem, Settings};

/// What the unit tests share.
#[cfg(test)]
pub(crate) mod test_models {
    use crate::Problem;

    /// A model shipped in `generated/models/`; panics when it does not load.
    pub fn model(name: &str) -> Problem {
        crate::spec::load(format!(
            "{}/../generated/models/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("shipped model loads")
    }
}
