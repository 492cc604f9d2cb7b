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
use crate::spec::names;
use crate::spec::problem::Precision;
use serde::Serialize;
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

/// The C folder for `program` (refused unless [`Program::validate`]
/// accepts it), in memory. `defaults` are the parameters
/// `<prefix>_default_params` fills in (in the order of `program.params`).
pub fn emit(
    program: &Program,
    defaults: &ParamValues,
    config: &Config,
) -> Result<Vec<EmittedFile>, Error> {
    program.validate()?;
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

/// Whether `name` can prefix every C symbol and file: an identifier, and no
/// name the spec validation refuses ([`crate::spec::names::reserved`]).
pub fn check_identifier(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        return Err(format!(
            "`{name}` cannot name a C symbol: expected letters, digits and `_`, not starting with a digit"
        ));
    }
    if let Some(why) = names::reserved(name) {
        return Err(format!("`{name}` cannot name a C symbol: it is {why}"));
    }
    Ok(())
}

/// A C field or variable name for an IR name (a keyword gets a trailing `_`).
fn c_name(name: &str) -> String {
    if names::C_KEYWORDS.contains(&name) {
        format!("{name}_")
    } else {
        name.to_string()
    }
}

/// The C spelling of the solver's floating-point type and its `<math.h>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CReal {
    /// `double` or `float`.
    pub ty: &'static str,
    /// The suffix of a literal of the type: `` or `f`.
    pub suffix: &'static str,
    /// The square root of the type: `sqrt` or `sqrtf`.
    pub sqrt: &'static str,
    /// Its fused multiply-add (one rounding, C99): `fma` or `fmaf`.
    pub fma: &'static str,
    /// Its infinity: `HUGE_VAL` or `HUGE_VALF`.
    pub huge: &'static str,
}

impl CReal {
    pub fn of(precision: Precision) -> CReal {
        match precision {
            Precision::F64 => CReal {
                ty: "double",
                suffix: "",
                sqrt: "sqrt",
                fma: "fma",
                huge: "HUGE_VAL",
            },
            Precision::F32 => CReal {
                ty: "float",
                suffix: "f",
                sqrt: "sqrtf",
                fma: "fmaf",
                huge: "HUGE_VALF",
            },
        }
    }
}

/// A constant of the solver's type that reads back as exactly `x` rounded
/// once to it: Rust's shortest round-trip form (`1.0`, `0.05`, `2.5e-16`,
/// all valid C), in f32 that of `x as f32` with an `f` suffix (`0.05f`: a
/// `float` literal, so no double is ever computed); negatives in
/// parentheses so they can follow any operator.
pub fn c_real(x: f64, precision: Precision) -> Result<String, Error> {
    let real = CReal::of(precision);
    let text = if x.is_nan() {
        return Err(internal("a NaN constant in the solver description".into()));
    } else if precision.round(x).is_infinite() {
        real.huge.to_string()
    } else {
        match precision {
            Precision::F64 => format!("{:?}", x.abs()),
            Precision::F32 => format!("{:?}f", (x as f32).abs()),
        }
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
            let text = c_real(x, Precision::F64).unwrap();
            let inner = text.trim_start_matches("(-").trim_end_matches(')');
            let back: f64 = inner.parse().unwrap();
            let back = if text.starts_with("(-") { -back } else { back };
            assert_eq!(back.to_bits(), x.to_bits(), "{x:?} printed as {text}");
            assert!(
                inner.contains('.') || inner.contains('e'),
                "{text} would be an integer constant in C"
            );
        }
        assert_eq!(c_real(1.0, Precision::F64).unwrap(), "1.0");
        assert_eq!(c_real(-2.5, Precision::F64).unwrap(), "(-2.5)");
        assert_eq!(
            c_real(f64::NEG_INFINITY, Precision::F64).unwrap(),
            "(-HUGE_VAL)"
        );
        assert!(c_real(f64::NAN, Precision::F64).is_err());
        assert_eq!(c_real(0.1, Precision::F32).unwrap(), "0.1f");
        assert_eq!(c_real(-2.5e-9, Precision::F32).unwrap(), "(-2.5e-9f)");
        assert_eq!(c_real(1e300, Precision::F32).unwrap(), "HUGE_VALF");
    }

    #[test]
    fn keywords_cannot_prefix_symbols() {
        assert!(check_identifier("double").is_err());
        assert!(check_identifier("bool").is_err() && check_identifier("math").is_err());
        assert!(check_identifier("9lives").is_err());
        assert!(check_identifier("ardrone_axis").is_ok());
        assert_eq!(c_name("for"), "for_");
    }
}
