//! `kernel_models` (src/lib.rs): the shipped planar model generated with
//! every dense block on loop kernels (`Kernels::Always`), as the Rust
//! module `ardrone_planar_kernels` in OUT_DIR; its spec is the shipped one
//! with only `name` changed, written next to it.

use std::path::{Path, PathBuf};

use fastmpc_codegen::describe::Kernels;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);
    let shipped = Path::new("../generated/models/ardrone_planar.toml");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={}", shipped.display());
    let text =
        std::fs::read_to_string(shipped).map_err(|e| format!("{}: {e}", shipped.display()))?;
    let from = "name = \"ardrone_planar\"";
    if !text.contains(from) {
        return Err(format!("{}: no line {from}", shipped.display()));
    }
    let spec = out.join("ardrone_planar_kernels.toml");
    let renamed = text.replacen(from, "name = \"ardrone_planar_kernels\"", 1);
    fastmpc_codegen::builder::write_derived_spec(&spec, &renamed, shipped)
        .map_err(|e| e.to_string())?;
    fastmpc_codegen::Builder::new()
        .spec(&spec)
        .kernels(Kernels::Always)
        .generate()
        .map_err(|e| e.to_string())?;
    Ok(())
}
