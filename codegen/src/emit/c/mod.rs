//! The C emitter: the solver description as a C99 folder ready to drop into
//! a firmware tree (`<name>.h`, `<name>.c`, `CMakeLists.txt`, `Makefile`,
//! `example_main.c`, `README.md`).
//!
//! The file skeletons are minijinja templates in `templates/c/`. This module
//! names the files and C symbols; `template.rs` gathers what the skeletons
//! are filled with (names, sizes, constants, fields) and `body.rs` prints
//! the kernel bodies from the [`Program`]. The arithmetic is exactly the
//! program's, one C operation per IR operation, so with `-ffp-contract=off`
//! the C computes bit for bit what the Rust emitter's module computes.

mod body;
mod template;
pub mod tools;

use minijinja::Environment;

use crate::describe::interp::ParamValues;
use crate::describe::ir::Program;
use crate::error::Error;
use template::Model;

pub use super::folder::{EmittedFile, write_files};
use super::folder::{environment, template_error};

/// The compiler flags the emitted C is written for (and checked with): the
/// warnings the build files pass, and no contraction of `a * b + c` into a
/// fused multiply-add, which would change the rounding.
pub const STRICT_FLAGS: [&str; 7] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-pedantic",
    "-Wshadow",
    "-Wconversion",
    "-ffp-contract=off",
];

/// How to name what is emitted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Config {
    /// Prefix of every C symbol and file name (default: the spec's name).
    /// Two builds of one spec linked into one program (e.g. at -O2 and -O3)
    /// need two prefixes.
    pub prefix: Option<String>,
    /// Where the spec came from, for the "generated from" lines.
    pub source: String,
}

impl Config {
    /// The spec's name as prefix; `source` names the spec file.
    pub fn new(source: impl Into<String>) -> Config {
        Config {
            prefix: None,
            source: source.into(),
        }
    }

    /// Use `prefix` instead of the spec's name.
    pub fn with_prefix(mut self, prefix: impl Into<String>) -> Config {
        self.prefix = Some(prefix.into());
        self
    }
}

/// The C folder for `program`, in memory. `defaults` are the parameters
/// `<prefix>_default_params` fills in (in the order of `program.params`).
pub fn emit(
    program: &Program,
    defaults: &ParamValues,
    config: &Config,
) -> Result<Vec<EmittedFile>, Error> {
    let prefix = config
        .prefix
        .clone()
        .unwrap_or_else(|| program.name.clone());
    check_identifier(&prefix).map_err(|e| Error::Usage(format!("prefix: {e}")))?;
    let model = Model::new(program, defaults, config, &prefix)?;
    let env = environment()?;
    let files = [
        ("c/solver.h", format!("{prefix}.h")),
        ("c/solver.c", format!("{prefix}.c")),
        ("c/CMakeLists.txt", "CMakeLists.txt".to_string()),
        ("c/Makefile", "Makefile".to_string()),
        ("c/example_main.c", "example_main.c".to_string()),
        ("c/README.md", "README.md".to_string()),
    ];
    files
        .into_iter()
        .map(|(template, name)| {
            Ok(EmittedFile {
                contents: render(&env, template, &model)?,
                name,
            })
        })
        .collect()
}

fn render(env: &Environment<'_>, template: &str, model: &Model) -> Result<String, Error> {
    env.get_template(template)
        .and_then(|t| t.render(model))
        .map_err(|e| template_error(template, e))
}

fn internal(message: String) -> Error {
    Error::Internal(format!("the C emitter: {message}"))
}

/// C keywords (C99 and later) that a field name must not be.
const C_KEYWORDS: [&str; 44] = [
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Bool",
    "_Complex",
    "_Imaginary",
    "bool",
    "true",
    "false",
    "alignas",
    "alignof",
    "static_assert",
    "thread_local",
];

fn check_identifier(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid || C_KEYWORDS.contains(&name) {
        return Err(format!(
            "`{name}` cannot name a C symbol: expected letters, digits and `_`, not starting with a digit, and no C keyword"
        ));
    }
    Ok(())
}

/// A C field or variable name for an IR name (a keyword gets a trailing `_`).
fn c_name(name: &str) -> String {
    if C_KEYWORDS.contains(&name) {
        format!("{name}_")
    } else {
        name.to_string()
    }
}

/// A `double` constant that reads back as exactly `x`: Rust's shortest
/// round-trip form (`1.0`, `0.05`, `2.5e-16`, all valid C), negatives in
/// parentheses so they can follow any operator.
pub fn c_double(x: f64) -> Result<String, Error> {
    let text = if x.is_nan() {
        return Err(internal("a NaN constant in the solver description".into()));
    } else if x.is_infinite() {
        "HUGE_VAL".to_string()
    } else {
        format!("{:?}", x.abs())
    };
    Ok(if x.is_sign_negative() {
        format!("(-{text})")
    } else {
        text
    })
}

/// A comment's text, safe inside `/* */`.
fn comment_text(text: &str) -> String {
    text.replace("*/", "* /").replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_print_so_they_read_back_exactly() {
        for x in [
            1.0,
            -2.0,
            0.05,
            0.1 + 0.2,
            2.220446049250313e-16,
            -1.7976931348623157e308,
            5e-324,
            1e21,
            -0.0,
        ] {
            let text = c_double(x).unwrap();
            let inner = text.trim_start_matches("(-").trim_end_matches(')');
            let back: f64 = inner.parse().unwrap();
            let back = if text.starts_with("(-") { -back } else { back };
            assert_eq!(back.to_bits(), x.to_bits(), "{x:?} printed as {text}");
            assert!(
                inner.contains('.') || inner.contains('e'),
                "{text} would be an integer constant in C"
            );
        }
        assert_eq!(c_double(1.0).unwrap(), "1.0");
        assert_eq!(c_double(-2.5).unwrap(), "(-2.5)");
        assert_eq!(c_double(f64::NEG_INFINITY).unwrap(), "(-HUGE_VAL)");
        assert!(c_double(f64::NAN).is_err());
    }

    #[test]
    fn keywords_cannot_prefix_symbols() {
        assert!(check_identifier("double").is_err());
        assert!(check_identifier("9lives").is_err());
        assert!(check_identifier("ardrone_axis").is_ok());
        assert_eq!(c_name("for"), "for_");
    }
}
