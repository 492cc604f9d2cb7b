//! The solvers generated in single precision (`solver.precision = "f32"`),
//! checked like the f64 ones: the f32 C holds no double anywhere (no
//! `double` in its text, warning-free under `-Wdouble-promotion
//! -Wfloat-conversion -Werror` beside the C tests' flags, and its Cortex-M4F
//! object calls no soft-double routine `__aeabi_d*`); an f64 and an f32
//! build of one spec link into one program (`--prefix`); and the interpreter
//! running the description in f32 equals the compiled f32 Rust and the f32
//! C bit for bit on 500 seeded instances per shipped model.
//!
//! The no_std f32 Rust for thumbv7em-none-eabihf is checked in `m4f/`,
//! which builds that target anyway.

use std::path::Path;
use std::process::Command;

use fastmpc_codegen::spec::problem::Precision;
use fastmpc_tests::c::*;
use fastmpc_tests::{MODELS, load_model};

const TMP: &str = env!("CARGO_TARGET_TMPDIR");

const INSTANCES: usize = 500;

const ARM_NM: &str = "arm-none-eabi-nm";

/// `compiler` with the strict flags, `NO_DOUBLE` and `extra` on `sources`;
/// panics with the compiler's words on an error or any warning.
fn compile(compiler: &str, extra: &[&str], args: &[&std::ffi::OsStr], what: &str) {
    let output = Command::new(compiler)
        .args(STRICT)
        .args(NO_DOUBLE)
        .args(extra)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() && stderr.trim().is_empty(),
        "{compiler} on {what} ({}):\n{stderr}",
        output.status
    );
}

/// The f32 C of every shipped model: no `double` in the source or the
/// header, warning-free with `-Wdouble-promotion -Wfloat-conversion
/// -Werror` on the host, and for the Cortex-M4F an object whose undefined
/// symbols include no `__aeabi_d*` (every operation in the FPU's single
/// precision; `sqrtf` is the only libm call).
#[test]
fn f32_c_has_no_double_anywhere() {
    let dir = scratch(TMP, "f32-no-double");
    let arm = require(ARM_GCC, "the Cortex-M4F object of the f32 C")
        && require(ARM_NM, "the soft-double check of the f32 C");
    for name in MODELS {
        // The model's own prefix, as m4f/ emits it: the same Cortex-M4F
        // object serves both (cached_compile).
        let prefix = name.to_string();
        let folder = emit_model_as(name, &dir, Precision::F32, &prefix);
        for file in [format!("{prefix}.c"), format!("{prefix}.h")] {
            let text = std::fs::read_to_string(folder.join(&file)).expect("read the emitted C");
            let line = text.lines().position(|l| {
                l.split(|c: char| !c.is_alphanumeric())
                    .any(|w| w == "double")
            });
            assert!(line.is_none(), "{file}:{}: `double`", line.unwrap_or(0) + 1);
        }
        // The front end gives the conversion warnings; the -O2 build of the
        // same file (the harness, below) gives the optimiser's.
        let source = folder.join(format!("{prefix}.c"));
        compile("gcc", &["-fsyntax-only"], &[source.as_os_str()], &prefix);
        if !arm {
            continue;
        }
        let object = dir.join(format!("{prefix}-m4f.o"));
        cortex_m4f_object(&folder, &prefix, Precision::F32, &object)
            .unwrap_or_else(|e| panic!("{e}"));
        let undefined = undefined_symbols(&object);
        assert!(
            undefined.iter().any(|s| s == "sqrtf"),
            "{prefix}: expected a call of sqrtf, found {undefined:?}"
        );
        let soft: Vec<&String> = undefined
            .iter()
            .filter(|s| s.starts_with("__aeabi_d"))
            .collect();
        assert!(soft.is_empty(), "{prefix}: soft-double calls {soft:?}");
    }
}

/// The undefined symbols of an ARM object (`arm-none-eabi-nm -u`).
fn undefined_symbols(object: &Path) -> Vec<String> {
    let output = Command::new(ARM_NM)
        .arg("-u")
        .arg(object)
        .output()
        .expect("run arm-none-eabi-nm");
    assert!(output.status.success(), "nm {}", object.display());
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().last().map(str::to_string))
        .collect()
}

/// `--prefix`: the f64 and the f32 C of one spec in one program, each
/// answering as its own precision's Rust does.
#[test]
fn f64_and_f32_builds_of_one_spec_link_into_one_program() {
    let name = "ardrone_axis";
    let dir = scratch(TMP, "f32-both");
    let f64_folder = emit_model_as(name, &dir, Precision::F64, "axis64");
    let f32_folder = emit_model_as(name, &dir, Precision::F32, "axis32");
    let main = dir.join("main.c");
    std::fs::write(
        &main,
        r#"#include <stdio.h>
#include "axis64.h"
#include "axis32.h"

int main(void)
{
    static axis64_workspace w64;
    static axis32_workspace w32;
    axis64_params p64;
    axis32_params p32;
    double u64[AXIS64_NU];
    float u32[AXIS32_NU];
    axis64_init(&w64);
    axis32_init(&w32);
    axis64_default_params(&p64);
    axis32_default_params(&p32);
    (void)axis64_solve(&w64, &p64);
    (void)axis32_solve(&w32, &p32);
    axis64_first_input(&w64, u64);
    axis32_first_input(&w32, u32);
    printf("%a %a\n", u64[0], (double)u32[0]);
    return 0;
}
"#,
    )
    .expect("write main.c");
    let binary = dir.join("both");
    let output = Command::new("gcc")
        .args(STRICT)
        .args(["-O2", "-I"])
        .arg(&f64_folder)
        .arg("-I")
        .arg(&f32_folder)
        .arg(&main)
        .arg(f64_folder.join("axis64.c"))
        .arg(f32_folder.join("axis32.c"))
        .args(["-lm", "-o"])
        .arg(&binary)
        .output()
        .expect("run gcc");
    assert!(
        output.status.success() && output.stderr.is_empty(),
        "gcc: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let out = run(&binary, None, "").unwrap_or_else(|e| panic!("{e}"));
    let words: Vec<f64> = out
        .split_whitespace()
        .map(|w| hexf(w).unwrap_or_else(|| panic!("{w:?} is not a %a number")))
        .collect();

    let problem = load_model(name);
    let params = fastmpc_codegen::instance::params_file::default_params(&problem);
    let step = Step::Solve {
        params,
        iterations: problem.settings.iterations as u32,
        step_by_step: false,
    };
    let first =
        |precision| match &rust_answers_in(&problem, std::slice::from_ref(&step), precision)[0] {
            Answer::Solve(o) => o.values[4],
            other => panic!("{other:?}"),
        };
    assert_eq!(
        words,
        [first(Precision::F64), first(Precision::F32)],
        "the first input of each build against its Rust"
    );
    assert_ne!(words[0], words[1], "f32 rounds differently from f64");
}

/// A C99 `%a` hexadecimal float (`0x1.8p+1`, `-0x0p+0`).
fn hexf(word: &str) -> Option<f64> {
    let (negative, rest) = match word.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, word),
    };
    let rest = rest.strip_prefix("0x")?;
    let (mantissa, exponent) = rest.split_once('p')?;
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let mut value = u64::from_str_radix(int, 16).ok()? as f64;
    for (i, digit) in frac.chars().enumerate() {
        value += f64::from(digit.to_digit(16)?) * 16f64.powi(-(i as i32 + 1));
    }
    let value = value * 2f64.powi(exponent.parse().ok()?);
    Some(if negative { -value } else { value })
}

/// The interpreter in f32, the generated f32 Rust and the f32 C (gcc -O2,
/// the harness with `-DREAL=float`) answer a seeded session of `name`
/// (warm starts, resets, step-by-step solves, iteration counts over the
/// cap, target states) bit for bit alike.
fn f32_interpreter_rust_and_c_agree(name: &str) {
    let problem = load_model(name);
    let dir = scratch(TMP, &format!("f32-bits-{name}"));
    let folder = emit_model_as(name, &dir, Precision::F32, name);
    let binary = dir.join("harness");
    compile_harness(
        "gcc",
        &folder,
        name,
        &["-O2", harness_real(Precision::F32)],
        &binary,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let rust = rust_model_in(name, Precision::F32);
    assert_eq!(
        query(&binary, None, "N")[1],
        rust.workspace_bytes().to_string(),
        "{name}: bytes of the f32 workspace"
    );

    let steps = session(&problem, 0xf32 ^ name.len() as u64, INSTANCES, true);
    let c = parse_answers(
        &run(&binary, None, &stdin_text(&problem, &steps)).unwrap_or_else(|e| panic!("{e}")),
    );
    let rust = rust_answers_in(&problem, &steps, Precision::F32);
    let interpreted = interpreted_answers::<f32>(&problem, &steps);
    let solves = c.iter().filter(|a| matches!(a, Answer::Solve(_))).count();
    assert!(solves >= INSTANCES, "{name}: {solves} solves answered");
    assert_same_bits(&format!("{name} in f32 (C vs Rust)"), &c, &rust);
    if let Some(difference) = bit_difference(&interpreted, &rust) {
        panic!("{name} in f32: the interpreter vs the generated Rust: {difference}");
    }
    // Not the f64 answers: the precision took effect.
    let f64_answers = rust_answers_in(&problem, &steps, Precision::F64);
    assert!(
        bit_difference(&rust, &f64_answers).is_some(),
        "{name}: the f32 solver answers as the f64 one"
    );
}

#[test]
fn axis_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("ardrone_axis");
}

#[test]
fn planar_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("ardrone_planar");
}

#[test]
fn masses_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("masses");
}

#[test]
fn crazyflie_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("crazyflie");
}

#[test]
fn crazyflie_t20_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("crazyflie_t20");
}

#[test]
fn crazyflie_ltv_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("crazyflie_ltv");
}

#[test]
fn axis_track_f32_interpreter_rust_and_c_agree_bit_for_bit() {
    f32_interpreter_rust_and_c_agree("axis_track");
}
