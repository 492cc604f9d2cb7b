//! The checked-in snapshot of the generated Rust for `ardrone_axis`
//! (generated/snapshot/ardrone_axis.rs) is what the generator writes now, so
//! a reviewer reads the real thing. Refresh it with
//! `FASTMPC_BLESS=1 cargo test --release -p fastmpc-tests --test suite -- rust_snapshot::`.

use std::path::PathBuf;

use fastmpc_codegen::pipeline;
use fastmpc_tests::model_path;

/// The module the generated crate's build.rs writes (the same source name).
fn axis_module() -> String {
    pipeline::load(model_path("ardrone_axis"), Default::default())
        .and_then(|model| model.rust_module("models/ardrone_axis.toml"))
        .expect("generates")
}

#[test]
fn axis_snapshot_is_fresh() {
    let now = axis_module();
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated/snapshot/ardrone_axis.rs");
    if std::env::var_os("FASTMPC_BLESS").is_some() {
        std::fs::write(&path, &now).expect("writes the snapshot");
        return;
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == now,
        "{} is stale: refresh it with `FASTMPC_BLESS=1 cargo test --release -p fastmpc-tests --test suite -- rust_snapshot::` and review the diff",
        path.display()
    );
}

/// The generated crate compiles exactly what the generator prints now, for
/// every shipped model (with the source name its build.rs passes), so with
/// `axis_snapshot_is_fresh` the crate compiles the snapshot's text.
#[test]
fn generated_crate_uses_the_same_generator() {
    let generated = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated");
    let shipped = std::fs::read_dir(generated.join("models"))
        .expect("generated/models")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "toml"))
        })
        .count();
    let modules = fastmpc_generated::sources::MODULES;
    assert_eq!(modules.len(), shipped, "one module per shipped spec");
    for &(spec, compiled) in modules {
        let now = pipeline::load(generated.join(spec), Default::default())
            .and_then(|model| model.rust_module(spec))
            .expect("generates");
        if compiled != now {
            let line = compiled
                .lines()
                .zip(now.lines())
                .position(|(a, b)| a != b)
                .map_or_else(|| "the end".to_string(), |i| format!("line {}", i + 1));
            panic!(
                "fastmpc-generated compiled another module for {spec} than the generator prints now (first difference at {line})"
            );
        }
    }
}
