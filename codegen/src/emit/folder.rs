//! Emitted folders: files in memory, written to disk, and the template
//! environment every skeleton in `templates/` is rendered with. Also the
//! standalone Rust crate of `generate --lang rust`.

use std::path::{Path, PathBuf};

use minijinja::{AutoEscape, Environment, UndefinedBehavior};

use crate::error::Error;

/// The skeletons, compiled in so the CLI works from any directory.
const TEMPLATES: [(&str, &str); 8] = [
    (
        "c/solver.h",
        include_str!("../../../templates/c/solver.h.j2"),
    ),
    (
        "c/solver.c",
        include_str!("../../../templates/c/solver.c.j2"),
    ),
    (
        "c/CMakeLists.txt",
        include_str!("../../../templates/c/CMakeLists.txt.j2"),
    ),
    (
        "c/Makefile",
        include_str!("../../../templates/c/Makefile.j2"),
    ),
    (
        "c/example_main.c",
        include_str!("../../../templates/c/example_main.c.j2"),
    ),
    (
        "c/README.md",
        include_str!("../../../templates/c/README.md.j2"),
    ),
    (
        "rust/Cargo.toml",
        include_str!("../../../templates/rust/Cargo.toml.j2"),
    ),
    (
        "rust/lib.rs",
        include_str!("../../../templates/rust/lib.rs.j2"),
    ),
];

/// One emitted file: its name inside the folder and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EmittedFile {
    pub name: String,
    pub contents: String,
}

/// Write emitted files under `dir`, creating directories as needed.
pub fn write_files(files: &[EmittedFile], dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut written = Vec::new();
    for f in files {
        let path = dir.join(&f.name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(Error::io(parent))?;
        }
        std::fs::write(&path, &f.contents).map_err(Error::io(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// The skeletons with strict undefined variables and no escaping.
pub(crate) fn environment() -> Result<Environment<'static>, Error> {
    let mut env = Environment::new();
    env.set_trim_blocks(true);
    env.set_lstrip_blocks(true);
    env.set_keep_trailing_newline(true);
    env.set_undefined_behavior(UndefinedBehavior::Strict);
    env.set_auto_escape_callback(|_| AutoEscape::None);
    for (name, source) in TEMPLATES {
        env.add_template(name, source)
            .map_err(|e| template_error(name, e))?;
    }
    Ok(env)
}

pub(crate) fn template_error(template: &str, e: minijinja::Error) -> Error {
    Error::Internal(format!("template `{template}` does not render: {e:#}"))
}

/// A standalone Rust crate `name` holding `module` (the build-script API's
/// module, [`crate::pipeline::Accepted::rust_module`]): `Cargo.toml`,
/// depending on `libm` only, and `src/lib.rs`.
pub fn rust_crate(name: &str, source: &str, module: &str) -> Result<Vec<EmittedFile>, Error> {
    let env = environment()?;
    let ctx = minijinja::context! {
        name => name,
        package => name.replace('_', "-"),
        source => source,
        version => env!("CARGO_PKG_VERSION"),
        module => module,
    };
    let render_ctx = |t: &str| -> Result<String, Error> {
        env.get_template(t)
            .and_then(|t| t.render(&ctx))
            .map_err(|e| template_error(t, e))
    };
    Ok(vec![
        EmittedFile {
            name: "Cargo.toml".into(),
            contents: render_ctx("rust/Cargo.toml")?,
        },
        EmittedFile {
            name: "src/lib.rs".into(),
            contents: render_ctx("rust/lib.rs")?,
        },
    ])
}
