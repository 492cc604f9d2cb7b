//! The names a spec may not take, in one place: spec validation refuses
//! them ([`crate::spec::lower`]) and the C emitter applies the same list to
//! a `--prefix`, so no name is accepted and then fails in an emitter.
//!
//! Names become symbols: the spec's `name` is the Rust module and the
//! prefix of every C symbol and file (`<name>.h`, `<name>_solve`), and
//! variable names become parameter fields (`lower_<var>`).

/// Rust keywords, strict and reserved, of every edition up to 2024.
pub const RUST_KEYWORDS: &[&str] = &[
    "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "crate",
    "do", "dyn", "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl",
    "in", "let", "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub", "ref",
    "return", "self", "static", "struct", "super", "trait", "true", "try", "type", "typeof",
    "unsafe", "unsized", "use", "virtual", "where", "while", "yield",
];

/// C keywords from C89 to C23, with the spellings standard headers define as
/// macros (`bool`, `complex`, `noreturn`, the `<iso646.h>` operators), which
/// a user's translation unit may have in scope when it includes the header.
pub const C_KEYWORDS: &[&str] = &[
    // C89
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
    "int",
    "long",
    "register",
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
    // C99
    "inline",
    "restrict",
    "_Bool",
    "_Complex",
    "_Imaginary",
    // C11
    "_Alignas",
    "_Alignof",
    "_Atomic",
    "_Generic",
    "_Noreturn",
    "_Static_assert",
    "_Thread_local",
    // C23
    "alignas",
    "alignof",
    "bool",
    "constexpr",
    "false",
    "nullptr",
    "static_assert",
    "thread_local",
    "true",
    "typeof",
    "typeof_unqual",
    "_BitInt",
    "_Decimal32",
    "_Decimal64",
    "_Decimal128",
    // macros of <complex.h>, <stdnoreturn.h>, <iso646.h>
    "complex",
    "imaginary",
    "noreturn",
    "and",
    "and_eq",
    "bitand",
    "bitor",
    "compl",
    "not",
    "not_eq",
    "or",
    "or_eq",
    "xor",
    "xor_eq",
];

/// Spec names the emitted files themselves would collide with: the C
/// standard headers (the folder is an include directory, so `math.h` of a
/// spec named `math` would shadow `<math.h>` in the solver and in the
/// firmware), the example's own `example_main.c`, and the crates the
/// emitted Rust names (`libm`) or every crate has (`core`, `std`, `alloc`).
pub const EMITTED_NAMES: &[&str] = &[
    // C89 to C23 standard headers
    "assert",
    "complex",
    "ctype",
    "errno",
    "fenv",
    "float",
    "inttypes",
    "iso646",
    "limits",
    "locale",
    "math",
    "setjmp",
    "signal",
    "stdalign",
    "stdarg",
    "stdatomic",
    "stdbit",
    "stdbool",
    "stdckdint",
    "stddef",
    "stdint",
    "stdio",
    "stdlib",
    "stdnoreturn",
    "string",
    "tgmath",
    "threads",
    "time",
    "uchar",
    "wchar",
    "wctype",
    // files of the emitted folder
    "example_main",
    // crates
    "libm",
    "core",
    "std",
    "alloc",
];

/// Why `name` cannot be a variable name, if it cannot: a Rust or C keyword.
pub fn keyword(name: &str) -> Option<&'static str> {
    match (RUST_KEYWORDS.contains(&name), C_KEYWORDS.contains(&name)) {
        (true, true) => Some("a Rust and C keyword"),
        (true, false) => Some("a Rust keyword"),
        (false, true) => Some("a C keyword"),
        (false, false) => None,
    }
}

/// Why `name` cannot name a solver (the Rust module, the C prefix), if it
/// cannot: a keyword, or a name the emitted files use themselves.
pub fn reserved(name: &str) -> Option<&'static str> {
    keyword(name).or_else(|| {
        EMITTED_NAMES.contains(&name).then_some(
            "a name the emitted code uses itself (a C standard header, a file of the folder or a crate)",
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lists_have_each_name_once() {
        for list in [RUST_KEYWORDS, C_KEYWORDS, EMITTED_NAMES] {
            let mut sorted = list.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), list.len());
        }
        assert_eq!(reserved("bool"), Some("a C keyword"));
        assert_eq!(reserved("fn"), Some("a Rust keyword"));
        assert_eq!(reserved("true"), Some("a Rust and C keyword"));
        assert_eq!(keyword("time"), None);
        assert!(reserved("math").is_some() && reserved("example_main").is_some());
        assert_eq!(reserved("ardrone_axis"), None);
    }
}
