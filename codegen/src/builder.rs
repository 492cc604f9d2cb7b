//! The build-script doorway, prost-build style:
//!
//! ```no_run
//! // build.rs: a bad spec fails the build with the same message the CLI prints
//! if let Err(e) = fastmpc_codegen::Builder::new().spec("models/ardrone_axis.toml").generate() {
//!     eprintln!("error: {e}");
//!     std::process::exit(1);
//! }
//! ```
//! and in the crate: `include!(concat!(env!("OUT_DIR"), "/ardrone_axis.rs"));`,
//! which defines `pub mod ardrone_axis`.

use std::path::{Path, PathBuf};

use crate::describe::{self, Options};
use crate::emit;
use crate::error::Error;

/// Generates one Rust solver module per spec into `OUT_DIR`.
#[derive(Debug, Clone, Default)]
pub struct Builder {
    specs: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    options: Options,
}

impl Builder {
    pub fn new() -> Builder {
        Builder::default()
    }

    /// Add a spec file (relative paths are relative to the crate being built).
    pub fn spec(mut self, path: impl AsRef<Path>) -> Builder {
        self.specs.push(path.as_ref().to_path_buf());
        self
    }

    /// Write into `dir` instead of `$OUT_DIR`.
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Builder {
        self.out_dir = Some(dir.as_ref().to_path_buf());
        self
    }

    /// Unroll the horizon too (straight-line code for every stage).
    pub fn unroll_horizon(mut self, on: bool) -> Builder {
        self.options.unroll_horizon = on;
        self
    }

    /// Validate every spec, then write `<name>.rs` for each. Emits
    /// `cargo:rerun-if-changed` for each spec when run from a build script.
    pub fn generate(self) -> Result<Vec<PathBuf>, Error> {
        let out_dir = match self.out_dir {
            Some(d) => d,
            None => PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
                Error::Params(
                    "OUT_DIR is not set: run from a build script or call out_dir()".into(),
                )
            })?),
        };
        let mut written = Vec::new();
        for spec in &self.specs {
            if std::env::var_os("CARGO").is_some() {
                println!("cargo:rerun-if-changed={}", spec.display());
            }
            let problem = crate::load(spec)?;
            let source = rust_source(&problem, self.options, &spec.display().to_string())?;
            let path = out_dir.join(format!("{}.rs", problem.name));
            std::fs::write(&path, source).map_err(|source| Error::Io {
                path: path.display().to_string(),
                source,
            })?;
            written.push(path);
        }
        Ok(written)
    }
}

/// The solver description of a validated problem; `source` names the spec in errors.
pub fn program(
    problem: &crate::Problem,
    options: Options,
    source: &str,
) -> Result<describe::Program, Error> {
    describe::describe(problem, options).map_err(|e| {
        Error::Spec(crate::SpecError {
            file: source.to_string(),
            field: "cost.q".into(),
            line_col: None,
            message: e.to_string(),
        })
    })
}

/// The Rust module for a validated problem.
pub fn rust_source(
    problem: &crate::Problem,
    options: Options,
    source: &str,
) -> Result<String, Error> {
    let program = program(problem, options, source)?;
    emit::rust::emit_module(&program, source).map_err(|e| {
        Error::Params(format!(
            "internal error: the emitted Rust does not parse: {e}"
        ))
    })
}
