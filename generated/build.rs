//! Generates one solver module per `models/*.toml` into OUT_DIR, and
//! `OUT_DIR/models.rs`, which `include!`s them all (in file-name order), so
//! a new spec in `models/` is a new module with no other edit.

use std::path::{Path, PathBuf};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let models = Path::new("models");
    // The folder itself, so that an added or removed spec reruns this.
    println!("cargo:rerun-if-changed={}", models.display());
    let mut specs: Vec<PathBuf> = std::fs::read_dir(models)
        .map_err(|e| format!("{}: {e}", models.display()))?
        .map(|entry| entry.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{}: {e}", models.display()))?;
    specs.retain(|p| p.extension().is_some_and(|x| x == "toml"));
    specs.sort();
    let builder = specs
        .iter()
        .fold(fastmpc_codegen::Builder::new(), |b, spec| b.spec(spec));
    let modules = builder.generate().map_err(|e| e.to_string())?;

    let includes: String = modules
        .iter()
        .map(|module| {
            let file = module
                .file_name()
                .ok_or_else(|| format!("{}: no file name", module.display()))?;
            Ok(format!(
                "include!(concat!(env!(\"OUT_DIR\"), \"/{}\"));\n",
                file.to_string_lossy()
            ))
        })
        .collect::<Result<_, String>>()?;
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);
    let path = out.join("models.rs");
    std::fs::write(&path, includes).map_err(|e| format!("{}: {e}", path.display()))
}
