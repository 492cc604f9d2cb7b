//! Fused multiply-adds (`[solver] fma = true`, `generate --fma true`,
//! `codegen/src/describe/fuse.rs`). The fused description is what every
//! emitter prints and the interpreter runs, each fused operation rounded
//! once (C99 `fma`/`fmaf`, Rust's `libm::fma`/`fmaf`, the interpreter's
//! `mul_add`), so:
//! - on every shipped model, in f64 and f32 (with FASTMPC_FULL_TESTS=1, as
//!   CI runs it; the short run builds no fused code), the emitted C (gcc -O2, with
//!   the C tests' `-ffp-contract=off`) and the emitted Rust (rustc) answer a
//!   seeded session bit for bit as the fused interpreter does;
//! - the fused solver's answers are the unfused ones (which equal the
//!   reference solver's bit for bit, `generated_vs_reference`) to rounding:
//!   1e-9 of the answers' scale in f64 over a session of warm solves;
//! - fusing keeps the flops (each fused operation counts the two it
//!   replaces) and removes as many operations as it fuses.
//!
//! The reference solver does not fuse: it computes with nalgebra's
//! products, a different order of rounding anyway, so the bit-for-bit
//! comparison of fused code is with the interpreter.

use fastmpc_codegen::describe::Options;
use fastmpc_codegen::describe::interp::Float;
use fastmpc_codegen::emit;
use fastmpc_codegen::pipeline::{self, Accepted};
use fastmpc_codegen::spec::problem::Precision;
use fastmpc_tests::c::*;
use fastmpc_tests::rust_harness::compile_rust_harness;
use fastmpc_tests::{CROSS_MODELS, model_path};

/// Sessions of the bit-for-bit comparison, per model and precision.
const INSTANCES: usize = 8;

fn fused(name: &str, precision: Precision, fma: bool) -> Accepted {
    let options = Options {
        precision: Some(precision),
        fma: Some(fma),
        ..Options::default()
    };
    pipeline::load(model_path(name), options).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn compare<F: Float>(name: &str, precision: Precision, dir: &std::path::Path) {
    let accepted = fused(name, precision, true);
    let folder = dir.join(format!("{name}-{}", precision.name()));
    accepted
        .write_c_folder(&emit::c::Config::new(format!("{name}.toml")), &folder)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let c_binary = folder.join("harness");
    compile_harness(
        "gcc",
        &folder,
        name,
        &["-O2", harness_real(precision)],
        &c_binary,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let rust_binary =
        compile_rust_harness(&accepted, &format!("{name}.toml"), &folder.join("rust"))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    let steps = session(
        &accepted.problem,
        0xf3a ^ name.len() as u64,
        INSTANCES,
        false,
    );
    let input = stdin_text(&accepted.problem, &steps);
    let interpreted = interpreted_answers_of::<F>(&accepted.program, &accepted.problem, &steps);
    for (language, binary) in [("C", &c_binary), ("Rust", &rust_binary)] {
        let answers = parse_answers(&run(binary, None, &input).unwrap_or_else(|e| panic!("{e}")));
        if let Some(d) = bit_difference(&answers, &interpreted) {
            panic!(
                "{name} ({}, fused): {language} against the interpreter: {d}",
                precision.name()
            );
        }
    }
}

#[test]
fn fused_c_and_rust_equal_the_fused_interpreter() {
    if !require("gcc", "the fused C") || !require("rustc", "the fused Rust") {
        return;
    }
    // Every model in both precisions is 24 builds, about a minute on 2
    // cores: the long run's (FASTMPC_FULL_TESTS=1, as CI does). The short
    // run keeps the interpreter's checks below and builds nothing.
    if !fastmpc_tests::full_tests(
        "fma::fused_c_and_rust_equal_the_fused_interpreter",
        "no fused C or Rust built",
    ) {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "fma");
    for name in CROSS_MODELS {
        compare::<f64>(name, Precision::F64, &dir);
        compare::<f32>(name, Precision::F32, &dir);
    }
}

#[test]
fn fused_answers_are_the_unfused_to_rounding() {
    for name in CROSS_MODELS {
        let (with, without) = (
            fused(name, Precision::F64, true),
            fused(name, Precision::F64, false),
        );
        let steps = session(&with.problem, 0xf3b ^ name.len() as u64, 16, false);
        let a = interpreted_answers_of::<f64>(&with.program, &with.problem, &steps);
        let b = interpreted_answers_of::<f64>(&without.program, &without.problem, &steps);
        let worst = assert_close(&format!("{name}: fused against unfused"), &a, &b, 1e-9);
        assert!(
            bit_difference(&a, &b).is_some(),
            "{name}: the fused answers equal the unfused bit for bit (worst {worst:e}): nothing was fused?"
        );
    }
}

#[test]
fn fusing_keeps_the_counts_and_fuses_a_fifth_of_the_flops_at_least() {
    for name in CROSS_MODELS {
        let (with, without) = (
            fused(name, Precision::F64, true).program,
            fused(name, Precision::F64, false).program,
        );
        for (what, f, g) in [
            ("iteration", with.layout.iterate, without.layout.iterate),
            ("solve", with.layout.solve, without.layout.solve),
        ] {
            let (a, b) = (with.counts(f), without.counts(g));
            assert_eq!(a.flops, b.flops, "{name}: flops of a {what}");
            assert_eq!(
                b.fused, 0,
                "{name}: unfused description has fused operations"
            );
            // Every fused operation took a multiplication and an addition:
            // a fifth of the flops at least on these models (most of them
            // are sums of products).
            assert!(
                5 * 2 * a.fused >= a.flops,
                "{name}: {} fused of {} flops per {what}",
                a.fused,
                a.flops
            );
            assert_eq!(
                (a.divisions, a.square_roots),
                (b.divisions, b.square_roots),
                "{name}: divisions and square roots of a {what}"
            );
        }
    }
}
