//! Names are identifiers, distinct where they share a namespace of the
//! emitted code (workspace fields, parameters, functions, constants).

use std::collections::HashSet;

use super::invalid;
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

/// Names the emitted Rust module declares itself at module level.
const RESERVED_CONSTANTS: [&str; 2] = ["SOFT_ROWS", "BOUND_NAMES"];

impl Program {
    pub(super) fn check_names(&self) -> Result<(), Invalid> {
        let api: Vec<&str> = crate::emit::api::constants(self)
            .iter()
            .map(|c| c.name)
            .chain(RESERVED_CONSTANTS)
            .collect();
        let groups: [(&str, Vec<&str>); 4] = [
            (
                "workspace field",
                self.arrays
                    .iter()
                    .map(|a| a.name.as_str())
                    .chain(self.scalars.iter().map(|s| s.name.as_str()))
                    .collect(),
            ),
            (
                "parameter",
                self.params.iter().map(|p| p.name.as_str()).collect(),
            ),
            (
                "function",
                self.functions.iter().map(|f| f.name.as_str()).collect(),
            ),
            (
                "constant",
                self.consts
                    .iter()
                    .map(|c| c.name.as_str())
                    .chain(api)
                    .collect(),
            ),
        ];
        for (what, names) in groups {
            let mut seen = HashSet::new();
            for name in names {
                if !is_identifier(name) {
                    return invalid(format!("{what} `{name}` is not an identifier"));
                }
                if !seen.insert(name) {
                    return invalid(format!("two of the {what}s are called `{name}`"));
                }
            }
        }
        if !is_identifier(&self.name) {
            return invalid(format!(
                "the module name `{}` is not an identifier",
                self.name
            ));
        }
        Ok(())
    }
}

/// Letters, digits and `_`, not starting with a digit, and no Rust keyword
/// (what `quote`'s identifiers take; C keywords the C emitter renames).
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !crate::spec::names::RUST_KEYWORDS.contains(&name)
}
