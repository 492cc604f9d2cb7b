//! The spec's text and the errors that point into it: byte spans turned into
//! line and column, the TOML syntax and serde schema errors put in words, so
//! that every section reports a [`SpecError`] the same way.

use std::ops::Range;

use serde_path_to_error::Segment;

use crate::error::SpecError;
use crate::spec::file::SpecFile;

use super::Source;

impl Source<'_> {
    /// 1-based line and column (in characters) of a byte offset.
    pub(super) fn line_col(&self, offset: usize) -> Option<(usize, usize)> {
        let before = self.text.get(..offset)?;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        Some((before.matches('\n').count() + 1, column))
    }

    /// Where a value sits; the empty span at 0 marks a default, written nowhere.
    pub(super) fn location(&self, span: &Range<usize>) -> Option<(usize, usize)> {
        if *span == (0..0) {
            None
        } else {
            self.line_col(span.start)
        }
    }

    pub(super) fn error(&self, field: impl Into<String>, message: impl Into<String>) -> SpecError {
        SpecError {
            file: self.file.to_string(),
            field: field.into(),
            line_col: None,
            message: message.into(),
        }
    }

    pub(super) fn error_at(
        &self,
        field: impl Into<String>,
        span: Range<usize>,
        message: impl Into<String>,
    ) -> SpecError {
        SpecError {
            line_col: self.location(&span),
            ..self.error(field, message)
        }
    }

    pub(super) fn deserialize(&self) -> Result<SpecFile, SpecError> {
        let document = toml::Deserializer::parse(self.text).map_err(|e| self.syntax_error(&e))?;
        serde_path_to_error::deserialize(document).map_err(|e| self.schema_error(e))
    }

    /// Not TOML at all: the parser knows where, not which field.
    pub(super) fn syntax_error(&self, e: &toml::de::Error) -> SpecError {
        let span = e.span();
        let mut message = e.message().trim().replace('\n', " ");
        if message == "duplicate key"
            && let Some(key) = span.clone().and_then(|s| self.text.get(s))
        {
            message = format!("duplicate key `{key}`; expected each key once per table");
        }
        SpecError {
            file: self.file.to_string(),
            field: String::new(),
            line_col: span.and_then(|s| self.line_col(s.start)),
            message: format!("invalid TOML: {message}"),
        }
    }

    /// Valid TOML that does not fit the spec: a wrong type, an unknown or a missing key.
    pub(super) fn schema_error(&self, e: serde_path_to_error::Error<toml::de::Error>) -> SpecError {
        let mut field = dotted_path(e.path());
        let inner = e.into_inner();
        let raw = inner.message().trim().replace('\n', " ");
        let message = if let Some(key) = quoted_after(&raw, "missing field `") {
            push_key(&mut field, key);
            format!("missing; expected a value for the required key `{key}`")
        } else if raw == "wanted string or table" {
            // toml's words for a non-string where an enum goes; `kind` is the only one.
            let expected = if field == "model.kind" {
                "\"continuous\" or \"discrete\""
            } else {
                "a string"
            };
            format!("invalid type; expected {expected}")
        } else if !raw.contains("expected") {
            // An untagged enum's message is only what it expected.
            format!("invalid type; expected {raw}")
        } else {
            in_words(&raw)
        };
        SpecError {
            line_col: inner.span().and_then(|s| self.location(&s)),
            ..self.error(field, message)
        }
    }
}

/// `model.a[1]`, from serde's path; `toml::Spanned`'s own fields left out.
pub(super) fn dotted_path(path: &serde_path_to_error::Path) -> String {
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key } if key.starts_with("$__serde_spanned") => {}
            Segment::Map { key } | Segment::Enum { variant: key } => push_key(&mut out, key),
            Segment::Unknown => push_key(&mut out, "?"),
        }
    }
    out
}

pub(super) fn push_key(path: &mut String, key: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(key);
}

/// The text between `prefix` and the next backtick.
pub(super) fn quoted_after<'m>(message: &'m str, prefix: &str) -> Option<&'m str> {
    let rest = message.split_once(prefix)?.1;
    rest.split('`').next()
}

/// serde names Rust types in its messages; say what to write instead.
pub(super) fn in_words(message: &str) -> String {
    let Some((head, expected)) = message.rsplit_once(", expected ") else {
        return message.to_string();
    };
    let words = match expected {
        "f64" => "a number",
        "usize" => "a non-negative integer",
        "a sequence" => "an array",
        "struct SoftSpec" => "a table { rho1 = <number>, rho2 = <number> }",
        "enum ModelKind" => "\"continuous\" or \"discrete\"",
        e if e.starts_with("struct ") => "a table",
        e => e,
    };
    format!("{head}, expected {words}")
}
