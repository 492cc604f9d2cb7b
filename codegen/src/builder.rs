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
//! which defines `pub mod ardrone_axis`. The work is [`crate::pipeline`]'s.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::describe::{Kernels, Options};
use crate::error::{Error, SpecError};
use crate::spec::problem::Precision;
use crate::{pipeline, spec};

/// Generates one Rust solver module per spec into `OUT_DIR`.
#[derive(Debug, Clone, Default)]
pub struct Builder {
    specs: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    options: Options,
}

impl Builder {
    /// A builder with no specs, writing into `$OUT_DIR`, with the default
    /// description options (the spec's precision, kernels where they pay).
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

    /// Generate in `precision` whatever the specs' `solver.precision` says.
    pub fn precision(mut self, precision: Precision) -> Builder {
        self.options.precision = Some(precision);
        self
    }

    /// Fused multiply-adds (one rounding each) whatever the specs'
    /// `solver.fma` says.
    pub fn fma(mut self, on: bool) -> Builder {
        self.options.fma = Some(on);
        self
    }

    /// Where dense blocks run as loop kernels ([`Kernels`]; `Auto` unless set).
    pub fn kernels(mut self, kernels: Kernels) -> Builder {
        self.options.kernels = kernels;
        self
    }

    /// Validate every spec and print its module, then write `<name>.rs`
    /// for each: nothing is written unless every spec is accepted and no two
    /// have the same `name`. Emits `cargo:rerun-if-changed` for each spec
    /// when run from a build script.
    pub fn generate(self) -> Result<Vec<PathBuf>, Error> {
        let out_dir = match self.out_dir {
            Some(d) => d,
            None => PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
                Error::Usage("OUT_DIR is not set: run from a build script or call out_dir()".into())
            })?),
        };
        let mut modules: Vec<(PathBuf, String)> = Vec::new();
        let mut named: HashMap<String, &Path> = HashMap::new();
        for spec in &self.specs {
            if std::env::var_os("CARGO").is_some() {
                println!("cargo:rerun-if-changed={}", spec.display());
            }
            let accepted = pipeline::load(spec, self.options)?;
            let name = &accepted.problem.name;
            if let Some(first) = named.insert(name.clone(), spec) {
                return Err(same_name(spec, first, name));
            }
            let source = accepted.rust_module(&spec.display().to_string())?;
            modules.push((out_dir.join(format!("{name}.rs")), source));
        }
        let mut written = Vec::new();
        for (path, source) in modules {
            std::fs::write(&path, source).map_err(Error::io(&path))?;
            written.push(path);
        }
        Ok(written)
    }
}

/// Write the spec `text`, derived in a build script from the spec file
/// `source` (another name, horizon or setting), to `path`, for
/// [`Builder::spec`]: only when `path` does not hold it already, and with
/// `source`'s modification time. The Builder prints `rerun-if-changed` for
/// `path`, and a file written while the script runs is newer than the run,
/// so the next `cargo` command would run the script, and rebuild its crate,
/// once more for nothing.
pub fn write_derived_spec(path: &Path, text: &str, source: &Path) -> Result<(), Error> {
    if !std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        std::fs::write(path, text).map_err(Error::io(path))?;
    }
    let modified = std::fs::metadata(source)
        .and_then(|m| m.modified())
        .map_err(Error::io(source))?;
    std::fs::File::options()
        .write(true)
        .open(path)
        .and_then(|f| f.set_modified(modified))
        .map_err(Error::io(path))
}

/// Two specs of one Builder named alike would write the same `<name>.rs`.
fn same_name(spec: &Path, first: &Path, name: &str) -> Error {
    let line_col = std::fs::read_to_string(spec)
        .ok()
        .and_then(|text| spec::lower::name_location(&text));
    Error::Spec(SpecError {
        file: spec.display().to_string(),
        field: "name".into(),
        line_col,
        message: format!(
            "{name:?} is the name of {} too, and both would be written to {name}.rs; \
             expected a name no other spec of this Builder has",
            first.display()
        ),
    })
}
