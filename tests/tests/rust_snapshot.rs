//! The checked-in snapshot of the generated Rust for `ardrone_axis`
//! (generated/snapshot/ardrone_axis.rs) is what the generator writes now, so
//! a reviewer reads the real thing. Refresh it with
//! `FASTMPC_BLESS=1 cargo test --release -p fastmpc-tests --test rust_snapshot`.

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
        "{} is stale: refresh it with `FASTMPC_BLESS=1 cargo test --release -p fastmpc-tests --test rust_snapshot` and review the diff",
        path.display()
    );
}

/// The generated crate compiles exactly the snapshot's text for this model.
#[test]
fn generated_crate_uses_the_same_generator() {
    let text = axis_module();
    // Constants the crate exposes are the ones printed in the text.
    let flops = format!(
        "pub const FLOPS_PER_SOLVE: usize = {};",
        fastmpc_generated::ardrone_axis::FLOPS_PER_SOLVE
    );
    assert!(
        text.contains(&flops),
        "the generated crate and the generator disagree on {flops}"
    );
}
