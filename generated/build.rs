//! Generates one solver module per `models/*.toml` into OUT_DIR, and
//! `OUT_DIR/models.rs`, which `include!`s them all (in file-name order), so
//! a new spec in `models/` is a new module with no other edit. The same
//! specs in f32 go to `OUT_DIR/f32/` (the crate's `f32` module).
//! `OUT_DIR/list.rs` is the list of them all, `for_each_model!`, which the
//! solver adapters of the controller, the runtime and the bench iterate.

use std::path::{Path, PathBuf};

use fastmpc_codegen::spec::problem::Precision;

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
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);
    // The f64 solvers at the top, the same specs in f32 under `f32/`.
    let modules = write_models(&specs, &out, Precision::F64)?;
    write_sources(&specs, &modules, &out)?;
    let single = out.join("f32");
    std::fs::create_dir_all(&single).map_err(|e| format!("{}: {e}", single.display()))?;
    write_models(&specs, &single, Precision::F32)?;
    write_list(&specs, &out)
}

/// `for_each_model!`: every module's name, f64 and f32 paths and what its
/// `Params` takes besides x0, w and the one target (see the crate doc).
fn write_list(specs: &[PathBuf], out: &Path) -> Result<(), String> {
    let mut entries = String::new();
    for spec in specs {
        let file = spec.display().to_string();
        let text = std::fs::read_to_string(spec).map_err(|e| format!("{file}: {e}"))?;
        let problem = fastmpc_codegen::spec::parse(&text, &file).map_err(|e| e.to_string())?;
        let params = match problem.polytopes.len() {
            _ if problem.runtime.any() => "other",
            0 => "bounds",
            1 => "polytope",
            _ => "other",
        };
        let name = &problem.name;
        entries.push_str(&format!(
            "            {name} {{ f64: $crate::{name}, f32: $crate::f32::{name}, params: {params} }}\n"
        ));
    }
    let text = format!(
        "/// Calls the callback with every module (see the crate doc).\n#[macro_export]\nmacro_rules! for_each_model {{\n    ($($callback:ident)::+) => {{\n        $($callback)::+! {{\n{entries}        }}\n    }};\n}}\n"
    );
    let path = out.join("list.rs");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Generate every spec in `precision` into `dir`, and `dir/models.rs`
/// including them all.
fn write_models(
    specs: &[PathBuf],
    dir: &Path,
    precision: Precision,
) -> Result<Vec<PathBuf>, String> {
    let builder = specs.iter().fold(
        fastmpc_codegen::Builder::new()
            .out_dir(dir)
            .precision(precision),
        |b, spec| b.spec(spec),
    );
    let modules = builder.generate().map_err(|e| e.to_string())?;
    let includes: String = modules
        .iter()
        .map(|module| format!("include!({:?});\n", module.display().to_string()))
        .collect();
    let path = dir.join("models.rs");
    std::fs::write(&path, includes).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(modules)
}

/// `sources::MODULES`: (spec, text) of each f64 module, for the test that
/// the crate compiles what the generator prints.
fn write_sources(specs: &[PathBuf], modules: &[PathBuf], out: &Path) -> Result<(), String> {
    let entries: String = specs
        .iter()
        .zip(modules)
        .map(|(spec, module)| {
            format!(
                "    ({:?}, include_str!({:?})),\n",
                spec.display().to_string(),
                module.display().to_string()
            )
        })
        .collect();
    let path = out.join("sources.rs");
    let text = format!("pub const MODULES: &[(&str, &str)] = &[\n{entries}];\n");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
}
