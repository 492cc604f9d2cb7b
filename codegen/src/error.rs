//! The errors of the generator's library API. Those about the user's input
//! (a spec, a params file, a spec whose Newton system is singular) name the
//! file, the field path, the line and column when known, and what was
//! expected, all printed the same way: `file[:line:col]: field `f`: message`.

use std::fmt;

use crate::describe::Singular;

/// `file[:line:col][: field `f`]: message`, the one shape of every located error.
fn located(
    f: &mut fmt::Formatter<'_>,
    file: &str,
    line_col: Option<(usize, usize)>,
    field: &str,
    message: &dyn fmt::Display,
) -> fmt::Result {
    write!(f, "{file}")?;
    if let Some((l, c)) = line_col {
        write!(f, ":{l}:{c}")?;
    }
    if field.is_empty() {
        write!(f, ": {message}")
    } else {
        write!(f, ": field `{field}`: {message}")
    }
}

/// A spec that cannot become a solver.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct SpecError {
    /// The spec file (or `<string>` when parsed from memory).
    pub file: String,
    /// Dotted field path, e.g. `cost.q` or `boxes[1].lower`.
    pub field: String,
    /// 1-based line and column, when the parser knows them.
    pub line_col: Option<(usize, usize)>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        located(f, &self.file, self.line_col, &self.field, &self.message)
    }
}

/// A params file (JSON) that does not fit the problem, or parameters that do not.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ParamsError {
    /// The params file (`<params>` for parameters built in memory).
    pub file: String,
    /// Dotted field path, e.g. `x0` or `polytopes[0].stages[3].a`; empty
    /// when the file is not JSON at all.
    pub field: String,
    /// 1-based line and column, when the JSON parser knows them.
    pub line_col: Option<(usize, usize)>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        located(f, &self.file, self.line_col, &self.field, &self.message)
    }
}

/// A valid spec whose Newton system is structurally singular: a variable
/// with no cost and no constraint row (found when describing the solver).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct SingularError {
    /// The spec file.
    pub file: String,
    /// What the user can change: the weight that would make the pivot
    /// positive, e.g. `cost.q[1]` (the variable's entry of one axis's weight).
    pub field: String,
    /// Where that weight is written, when known.
    pub line_col: Option<(usize, usize)>,
    /// The variable and the stage of the zero pivot.
    pub singular: Singular,
}

impl fmt::Display for SingularError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        located(f, &self.file, self.line_col, &self.field, &self.singular)
    }
}

/// Any error of the generator's library API, by kind, so a caller can tell
/// its user's mistakes (`Spec`, `Params`, `Singular`, `Usage`) from a
/// missing tool or file (`Tool`, `Io`) and from a bug of ours (`Internal`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The spec file is not a valid spec.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The params file or the parameters do not fit the problem.
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// The spec is valid but its Newton system is structurally singular.
    #[error(transparent)]
    Singular(#[from] SingularError),
    /// The caller asked for what cannot be done: no `OUT_DIR` outside a
    /// build script, a C prefix that is not an identifier, two specs of
    /// one `Builder` with the same name.
    #[error("{0}")]
    Usage(String),
    /// An external tool (`make`, `valgrind`) could not run or failed.
    #[error("{tool}: {message}")]
    Tool { tool: String, message: String },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A bug of the generator (an emitted file that does not parse, a
    /// template that does not render, a description an emitter cannot print).
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    /// An [`Error::Io`] on `path`.
    pub fn io(path: impl AsRef<std::path::Path>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.as_ref().display().to_string();
        move |source| Error::Io { path, source }
    }
}
