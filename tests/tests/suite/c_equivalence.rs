//! The emitted C against the generated Rust, on the host: compiled with gcc
//! (the warning flags and -Werror), driven through
//! `tests/c/harness.c` on 500 seeded random instances per shipped model
//! (warm starts, resets, step-by-step solves, iteration counts over the cap,
//! target states), and equal bit for bit. Both print the same description
//! operation by operation, neither contracts multiply-adds, and sqrt is
//! correctly rounded in both, so no tolerance is needed on x86-64.
//! The same run under AddressSanitizer and UndefinedBehaviorSanitizer must
//! be clean (any report ends the harness with an error), and the emitted
//! Makefile, CMakeLists.txt and example must build and print the first input.

use std::process::Command;

use fastmpc_codegen::describe::interp::param_values;
use fastmpc_codegen::describe::{Kernels, Options};
use fastmpc_codegen::instance::params_file::default_params;
use fastmpc_tests::c::*;
use fastmpc_tests::load_model;

/// Where the scratch folders go.
const TMP: &str = env!("CARGO_TARGET_TMPDIR");

const INSTANCES: usize = 500;

/// Compile the harness for `name` with `flags`, run the seeded session, and
/// compare every answer with the generated Rust bit for bit.
fn c_equals_rust(name: &str, tag: &str, flags: &[&str]) {
    c_equals_rust_with(name, tag, flags, Options::default());
}

/// [`c_equals_rust`] with the C described with `options`.
fn c_equals_rust_with(name: &str, tag: &str, flags: &[&str], options: Options) {
    let problem = load_model(name);
    let dir = scratch(TMP, &format!("{tag}-{name}"));
    let folder = emit_model_with(name, &dir, options);
    let binary = dir.join("harness");
    compile_harness("gcc", &folder, name, flags, &binary).unwrap_or_else(|e| panic!("{e}"));

    let rust = rust_model(name);
    let sizes = query(&binary, None, "N");
    let n_params: usize = param_values(&problem, &default_params(&problem))
        .iter()
        .map(Vec::len)
        .sum();
    // The kernels' arrays are workspace the unrolled Rust does not have.
    let bytes = match options.kernels {
        Kernels::Auto => rust.workspace_bytes().to_string(),
        _ => sizes[1].clone(),
    };
    assert_eq!(
        sizes,
        [n_params.to_string(), bytes],
        "{name}: doubles in the params, bytes of the workspace"
    );
    assert_eq!(
        query(&binary, None, "B"),
        rust.bound_names(),
        "{name}: bound names"
    );
    let defaults: Vec<f64> = param_values(&problem, &default_params(&problem))
        .into_iter()
        .flatten()
        .collect();
    let c_defaults = query_doubles(&binary, None, "D");
    assert_eq!(
        c_defaults.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        defaults.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        "{name}: default params"
    );

    let steps = session(&problem, 0xc0de ^ name.len() as u64, INSTANCES, true);
    let out = run(&binary, None, &stdin_text(&problem, &steps))
        .unwrap_or_else(|e| panic!("{name} {tag}: {e}"));
    let c = parse_answers(&out);
    let expected = rust_answers(&problem, &steps);
    let solves = c.iter().filter(|a| matches!(a, Answer::Solve(_))).count();
    assert!(solves >= INSTANCES, "{name}: {solves} solves answered");
    assert_same_bits(&format!("{name} ({tag})"), &c, &expected);
}

#[test]
fn axis_c_equals_rust_bit_for_bit() {
    c_equals_rust("ardrone_axis", "o2", &["-O2"]);
}

#[test]
fn planar_c_equals_rust_bit_for_bit() {
    c_equals_rust("ardrone_planar", "o2", &["-O2"]);
}

#[test]
fn masses_c_equals_rust_bit_for_bit() {
    c_equals_rust("masses", "o2", &["-O2"]);
}

#[test]
fn crazyflie_c_equals_rust_bit_for_bit() {
    c_equals_rust("crazyflie", "o2", &["-O2"]);
}

#[test]
fn crazyflie_t20_c_equals_rust_bit_for_bit() {
    c_equals_rust("crazyflie_t20", "o2", &["-O2"]);
}

/// Issue 20: A(k), B(k) and the target per stage at run time.
#[test]
fn crazyflie_ltv_c_equals_rust_bit_for_bit() {
    c_equals_rust("crazyflie_ltv", "o2", &["-O2"]);
}

/// Issue 20: the target per stage and the diagonal weights at run time.
#[test]
fn axis_track_c_equals_rust_bit_for_bit() {
    c_equals_rust("axis_track", "o2", &["-O2"]);
}

/// The C with every dense block on loop kernels (`--kernels always`: the
/// Riccati recursion's products and solves, the residuals' and the start's
/// matrix-vector products) against the generated Rust of the planar model
/// (Riccati, unrolled): both equal the reference bit for bit, so they must
/// equal each other, at -O2 and at -O3 (where gcc vectorises the loops).
#[test]
fn planar_c_on_kernels_equals_rust_bit_for_bit() {
    let kernels = Options {
        kernels: Kernels::Always,
        ..Options::default()
    };
    c_equals_rust_with("ardrone_planar", "kernels-o2", &["-O2"], kernels);
    c_equals_rust_with("ardrone_planar", "kernels-o3", &["-O3"], kernels);
}

/// The generated Rust on loop kernels (`kernel_models`, tests/build.rs)
/// against the generated Rust of the same planar model unrolled, on the
/// seeded session: equal bit for bit (each equals the reference).
#[test]
fn planar_rust_on_kernels_equals_rust_unrolled_bit_for_bit() {
    let problem = load_model("ardrone_planar");
    let steps = session(&problem, 0x6e75, INSTANCES, true);
    let mut kernels = rust_model("ardrone_planar_kernels");
    let got: Vec<Answer> = steps
        .iter()
        .filter_map(|s| kernels.answer(&problem, s))
        .collect();
    let expected = rust_answers(&problem, &steps);
    assert!(got.len() >= INSTANCES, "{} answers", got.len());
    assert_same_bits(
        "ardrone_planar, Rust on kernels vs unrolled",
        &got,
        &expected,
    );
}

/// What the benchmark links: -O3 must not change a bit either.
#[test]
fn axis_c_at_o3_equals_rust_bit_for_bit() {
    c_equals_rust("ardrone_axis", "o3", &["-O3"]);
}

/// Why the build files set -ffp-contract=off: with fused multiply-adds
/// allowed (on a CPU that has them) the same C no longer matches the Rust,
/// and the bit-for-bit comparison sees it.
#[test]
fn fused_multiply_adds_would_change_the_bits() {
    let has_fma = std::fs::read_to_string("/proc/cpuinfo")
        .is_ok_and(|info| info.split_whitespace().any(|flag| flag == "fma"));
    if !has_fma || !cfg!(target_arch = "x86_64") {
        println!("no FMA on this CPU: skipping the contraction check");
        return;
    }
    let name = "ardrone_axis";
    let problem = load_model(name);
    let dir = scratch(TMP, "fma");
    let folder = emit_model(name, &dir);
    let binary = dir.join("harness");
    // Later flags win: this undoes the -ffp-contract=off of STRICT.
    compile_harness(
        "gcc",
        &folder,
        name,
        &["-O2", "-mfma", "-ffp-contract=fast"],
        &binary,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let steps = session(&problem, 0xf3a, 20, false);
    let c = parse_answers(&run(&binary, None, &stdin_text(&problem, &steps)).unwrap());
    let rust = rust_answers(&problem, &steps);
    let difference = bit_difference(&c, &rust);
    assert!(
        difference.is_some(),
        "with FMA contraction the C still matched bit for bit"
    );
    println!("with FMA contraction: {}", difference.unwrap_or_default());
    // Still the same solution up to round-off: a few Newton iterations of a
    // barrier problem amplify it (1.5e-8 of the answers' scale on this
    // session with the Riccati recursion, 6 iterations).
    assert_close("contracted", &c, &rust, 1e-7);
}

const SANITIZE: [&str; 5] = [
    "-O1",
    "-g1",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
];

#[test]
fn axis_c_is_clean_under_asan_and_ubsan() {
    c_equals_rust("ardrone_axis", "asan", &SANITIZE);
}

#[test]
fn planar_c_is_clean_under_asan_and_ubsan() {
    c_equals_rust("ardrone_planar", "asan", &SANITIZE);
}

#[test]
fn masses_c_is_clean_under_asan_and_ubsan() {
    c_equals_rust("masses", "asan", &SANITIZE);
}

/// The T = 10 quadrotor only: its T = 20 variant is the same code with
/// other loop bounds and numbers, and each sanitizer build costs seconds.
#[test]
fn crazyflie_c_is_clean_under_asan_and_ubsan() {
    c_equals_rust("crazyflie", "asan", &SANITIZE);
}

/// The sanitizer run can fail: an out-of-bounds read is reported and ends
/// the harness with an error, which `run` turns into `Err`.
#[test]
fn sanitizer_reports_fail_the_run() {
    let dir = scratch(TMP, "asan-probe");
    let source = dir.join("probe.c");
    std::fs::write(
        &source,
        "int main(void)\n{\n    static double v[4];\n    volatile int i = 4;\n    return (int)v[i];\n}\n",
    )
    .expect("write the probe");
    let binary = dir.join("probe");
    let status = Command::new("gcc")
        .args(SANITIZE)
        .arg(&source)
        .arg("-o")
        .arg(&binary)
        .status()
        .expect("run gcc");
    assert!(status.success(), "the probe compiles");
    let result = run(&binary, None, "");
    assert!(
        result.is_err(),
        "an out-of-bounds read passed the sanitizer: {result:?}"
    );
}

/// The emitted Makefile builds the library and the example, at -O0, -O2 and
/// -O3 without a warning; the example prints the first input the generated
/// Rust computes on the spec's default parameters.
#[test]
fn make_builds_the_example_and_it_prints_the_rust_first_input() {
    let name = "ardrone_axis";
    let problem = load_model(name);
    let dir = scratch(TMP, "make");
    let folder = emit_model(name, &dir);
    let mut rust = fastmpc_generated::ardrone_axis::Solver::new();
    let mut p = fastmpc_generated::ardrone_axis::Params::zeroed();
    let defaults = default_params(&problem);
    p.x0.copy_from_slice(defaults.x0.as_slice());
    p.w.copy_from_slice(defaults.w.as_slice());
    p.target.copy_from_slice(defaults.target.as_slice());
    for (slot, field) in p.bounds_mut().into_iter().enumerate() {
        *field = defaults.bounds[slot];
    }
    let _ = rust.solve(&p);
    let expected = rust.first_input();

    for opt in ["-O0", "-O2", "-O3"] {
        let build = dir.join(format!("build{opt}"));
        let output = Command::new("make")
            .arg("-C")
            .arg(&folder)
            .arg(format!("OPT={opt}"))
            .arg("CFLAGS=-Werror")
            .arg(format!("BUILD={}", build.display()))
            .output()
            .expect("run make");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success() && !stderr.contains("warning"),
            "make {opt}: {}\n{stderr}",
            output.status
        );
        let out = run(&build.join("example"), None, "").unwrap_or_else(|e| panic!("{e}"));
        let printed: Vec<f64> = out
            .lines()
            .filter_map(|l| l.strip_prefix("du0["))
            .map(|l| l.split(" = ").nth(1).expect("du0[i] = v").parse().unwrap())
            .collect();
        assert_eq!(printed, expected, "{opt}: the example's first input\n{out}");
        assert!(out.contains("code 0"), "{opt}: status\n{out}");
    }
}

/// The emitted CMakeLists.txt configures and builds the example.
#[test]
fn cmake_builds_the_library_and_the_example() {
    if !require("cmake", "the CMake build of the emitted C") {
        return;
    }
    let name = "ardrone_axis";
    let dir = scratch(TMP, "cmake");
    let folder = emit_model(name, &dir);
    let build = dir.join("build");
    for args in [
        vec![
            "-S".to_string(),
            folder.display().to_string(),
            "-B".into(),
            build.display().to_string(),
            "-DCMAKE_BUILD_TYPE=Release".into(),
            "-DCMAKE_C_FLAGS=-Werror".into(),
        ],
        vec!["--build".into(), build.display().to_string()],
    ] {
        let output = Command::new("cmake").args(&args).output().expect("cmake");
        assert!(
            output.status.success(),
            "cmake {args:?}: {}\n{}\n{}",
            output.status,
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
    }
    assert!(build.join(format!("lib{name}.a")).exists(), "the library");
    let out =
        run(&build.join(format!("{name}_example")), None, "").unwrap_or_else(|e| panic!("{e}"));
    assert!(out.contains("du0[0] = "), "{out}");
}

/// What the benchmark calls: an emitted folder with its own prefix, built by
/// `tools::make` into a static library, and callgrind's count of the
/// instructions inside `<prefix>_solve`, per counted flop, within a window
/// about today's count: 2.14 instructions per flop at -O2 (gcc 12, x86_64,
/// 2026-12-21, commit 23af46d). Callgrind counts the same binary the same
/// way whatever the load, so the window only has to absorb compiler
/// versions; a change that adds or saves a third of the instructions
/// leaves it and must move the window on purpose.
#[test]
fn callgrind_counts_the_instructions_of_one_solve() {
    use fastmpc_codegen::emit::c::{self, tools};
    // Fails under CI=true when valgrind is missing (a skip would pass).
    if !require("valgrind", "the instruction count") {
        return;
    }
    let dir = scratch(TMP, "callgrind");
    let prefix = "axis_bench";
    let folder = dir.join(prefix);
    fastmpc_codegen::pipeline::load(
        fastmpc_tests::model_path("ardrone_axis"),
        Default::default(),
    )
    .and_then(|model| {
        model.write_c_folder(
            &c::Config::new("ardrone_axis.toml").with_prefix(prefix),
            &folder,
        )
    })
    .expect("emit");
    let built = tools::make(&folder, &dir.join("build-o2"), prefix, "-O2").expect("make");
    assert!(built.library.is_file(), "{}", built.library.display());
    let per_solve = tools::callgrind_instructions_per_solve(&built, prefix, 20).expect("callgrind");
    let flops = fastmpc_generated::ardrone_axis::FLOPS_PER_SOLVE as f64;
    println!(
        "ardrone_axis at -O2: {per_solve:.0} instructions per solve, {:.2} per flop",
        per_solve / flops
    );
    assert!(
        (1.5 * flops..=3.0 * flops).contains(&per_solve),
        "{per_solve} instructions per solve for {flops} flops"
    );
}
