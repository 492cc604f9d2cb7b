//! The emitted Rust of any accepted spec, compiled and driven like the C:
//! `tests/rust/harness.rs` speaks `tests/c/harness.c`'s protocol, so
//! [`crate::c::stdin_text`], [`crate::c::run`] and [`crate::c::parse_answers`]
//! serve both, and a spec nobody shipped (a random one) is checked in Rust
//! as in C. The shipped models' Rust is compiled into the generated crate
//! instead ([`crate::c::rust_model`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use fastmpc_codegen::Problem;
use fastmpc_codegen::describe::Program;
use fastmpc_codegen::pipeline::Accepted;
use fastmpc_codegen::spec::problem::Precision;

/// rustc's flags for the harness: the workspace's edition, warnings as
/// errors (as the generated crate builds), not optimised: the rounding is
/// the same at every level (Rust never contracts a multiply-add), a module
/// compiles in 1.7 s instead of 4.1 s at opt-level 1, and the debug build
/// checks integer overflow besides the bounds.
const RUSTC_FLAGS: [&str; 6] = [
    "--edition=2024",
    "-C",
    "opt-level=0",
    "-D",
    "warnings",
    "--crate-type=bin",
];

/// `model.rs`: the emitted module, its real and the params filler in the
/// order of the description's parameters (that of `params_from_values`).
fn model_glue(problem: &Problem, program: &Program) -> String {
    let real = match program.precision {
        Precision::F64 => "f64",
        Precision::F32 => "f32",
    };
    let mut text = format!(
        "include!(\"solver.rs\");\nuse {} as solver;\n/// The solver's real.\ntype R = {real};\n\n",
        problem.name
    );
    text += "/// Every field of the params, in the description's order.\n";
    text += "fn fill_params(p: &mut solver::Params, words: &mut Words) {\n";
    for par in &program.params {
        let _ = writeln!(text, "    Fill::fill(&mut p.{}, words);", par.name);
    }
    text += "}\n";
    text
}

/// The `libm` rlib this test binary's build compiled (the generated
/// modules' only dependency), from the folder the test binary runs in.
fn libm_rlib() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("the test binary: {e}"))?;
    let deps = exe.parent().ok_or("the test binary has no folder")?;
    let mut found: Vec<PathBuf> = std::fs::read_dir(deps)
        .map_err(|e| format!("{}: {e}", deps.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("liblibm-") && n.ends_with(".rlib"))
        })
        .collect();
    found.sort();
    found
        .pop()
        .ok_or_else(|| format!("no liblibm-*.rlib in {}", deps.display()))
}

/// Emit `accepted`'s Rust into `folder` with the harness, compile it with
/// rustc; the binary's path, or an error with rustc's output.
pub fn compile_rust_harness(
    accepted: &Accepted,
    source: &str,
    folder: &Path,
) -> Result<PathBuf, String> {
    let module = accepted
        .rust_module(source)
        .map_err(|e| format!("Rust emitter: {e}"))?;
    std::fs::create_dir_all(folder).map_err(|e| format!("{}: {e}", folder.display()))?;
    let write = |name: &str, text: &str| {
        let path = folder.join(name);
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
    };
    write("solver.rs", &module)?;
    write(
        "model.rs",
        &model_glue(&accepted.problem, &accepted.program),
    )?;
    write("harness.rs", include_str!("../rust/harness.rs"))?;
    let libm = libm_rlib()?;
    let binary = folder.join("harness");
    let output = Command::new("rustc")
        .args(RUSTC_FLAGS)
        .arg("--extern")
        .arg(format!("libm={}", libm.display()))
        .arg(folder.join("harness.rs"))
        .arg("-o")
        .arg(&binary)
        .output()
        .map_err(|e| format!("cannot run rustc: {e}"))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "rustc on {}: {}:\n{stderr}",
            folder.display(),
            output.status
        ));
    }
    Ok(binary)
}
