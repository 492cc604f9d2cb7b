//! The checked-in C of the shipped models (`generated/c/<name>/`) is what the
//! emitter writes now, and `generate --lang rust` writes a crate that is the
//! build-script module plus a Cargo.toml depending on libm only.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use fastmpc_codegen::emit::c;
use fastmpc_codegen::pipeline::{self, Accepted};
use fastmpc_tests::{MODELS, model_path};

/// A shipped model through the pipeline, as the CLI takes it.
fn accepted(name: &str) -> Accepted {
    pipeline::load(model_path(name), Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn checked_in(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../generated/c")
        .join(name)
}

fn refresh_command(name: &str) -> String {
    format!(
        "cargo run -p fastmpc-codegen -- generate generated/models/{name}.toml --lang c --out generated/c/{name}"
    )
}

#[test]
fn checked_in_c_is_what_the_emitter_writes() {
    for name in MODELS {
        let files = accepted(name)
            .c_folder(&c::Config::new(format!("{name}.toml")))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let dir = checked_in(name);
        let refresh = refresh_command(name);
        let on_disk: BTreeSet<String> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}; create it with `{refresh}`", dir.display()))
            .map(|e| e.expect("a directory entry"))
            // Build folders (`make` writes build/) are not the emitter's.
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        let emitted: BTreeSet<String> = files.iter().map(|f| f.name.clone()).collect();
        assert_eq!(
            on_disk,
            emitted,
            "{}: other files than the emitter writes; refresh with `{refresh}` (after removing the folder)",
            dir.display()
        );
        for f in &files {
            let path = dir.join(&f.name);
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if text != f.contents {
                let line = text
                    .lines()
                    .zip(f.contents.lines())
                    .position(|(a, b)| a != b)
                    .map_or_else(|| "the end".to_string(), |i| format!("line {}", i + 1));
                panic!(
                    "{} is stale (first difference at {line}): refresh it with `{refresh}`",
                    path.display()
                );
            }
        }
    }
}

/// A scratch folder outside the workspace (a crate inside it would be taken
/// for a missing workspace member).
fn outside_scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fastmpc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn rust_crate_is_the_builder_module_and_builds_with_libm_only() {
    let name = "ardrone_axis";
    let model = accepted(name);
    let source = format!("{name}.toml");
    let files = model.rust_crate(&source).expect("the crate");
    let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["Cargo.toml", "src/lib.rs"]);

    let manifest: toml::Table = files[0].contents.parse().expect("Cargo.toml parses");
    let dependencies = manifest["dependencies"].as_table().expect("[dependencies]");
    assert_eq!(
        dependencies.keys().collect::<Vec<_>>(),
        ["libm"],
        "the crate depends on libm only"
    );
    assert!(!manifest.contains_key("build-dependencies"));
    let module = model.rust_module(&source).expect("the module");
    assert!(
        files[1].contents.contains(&module),
        "src/lib.rs holds the builder's module"
    );
    assert!(files[1].contents.contains("#![no_std]"));

    let dir = outside_scratch("rust-crate");
    pipeline::write_files(&files, &dir).expect("write the crate");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(cargo)
        .arg("check")
        .arg("--offline")
        .arg("--quiet")
        .arg("--manifest-path")
        .arg(dir.join("Cargo.toml"))
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        output.status.success(),
        "cargo check of the standalone crate: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
}
