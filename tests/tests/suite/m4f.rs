//! The emitted C on an emulated Cortex-M4F: bare metal under
//! `qemu-system-arm -M mps2-an386` (tests/m4f: vector table, FPU enable,
//! semihosting for the files and the output), built with
//! `arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard`.
//! It runs the C tests' harness (`tests/c/harness.c`) on a seeded session of
//! every shipped model and must answer what the host's build answers, bit for
//! bit; and it counts the instructions per solve of a closed loop with
//! `-icount shift=0` and the SysTick (calibrated on a loop of known length),
//! printed as a table and written as JSON to `target/measurements/m4f-<c|rust>-<f64|f32>.json`
//! (`fastmpc-measure m4f` renders them into docs/measurements.md). The same for the solvers in
//! f32 (the C with the harness's -DREAL=float, the Rust firmware's
//! `<name>_f32` models), whose estimate at 168 MHz adds the 13 extra cycles
//! of each VDIV.F32 and VSQRT.F32 (14 each; the interpreter counts them on
//! the same solves) to one cycle per instruction. And tinympc-rs 0.2 in the
//! same Rust firmware on the Crazyflie, counted beside our f32 solver of it
//! on the same closed loop, with each plan's hard-row violation
//! (`target/measurements/m4f-tinympc.json`).
//!
//! A missing tool is reported in one line and skips the test, except under
//! CI=true, where it fails (`.ci/run` installs them).
//! They run with FASTMPC_FULL_TESTS=1 (as `.ci/run` does) and are skipped,
//! in one line, without it ([`fastmpc_tests::firmware_studies`]).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fastmpc_codegen::describe::interp::{Machine, param_values};
use fastmpc_codegen::spec::problem::Precision;
use fastmpc_tests::c::*;
use fastmpc_tests::{CROSS_MODELS, closed_loop, load_model};

const QEMU: &str = "qemu-system-arm";
/// Harness sessions per model under emulation (the soft-float doubles make a
/// solve of the masses about 0.1 s of emulated time).
const INSTANCES: usize = 12;
/// Warm-started closed-loop solves counted per model.
const COUNTED_STEPS: usize = 12;
/// Instructions per SysTick tick under `-icount shift=0` on mps2-an386 (1 ns
/// per instruction, a 25 MHz SysTick), checked by the calibration loop.
const INSTRUCTIONS_PER_TICK: u64 = 40;
/// The calibration loop's length in instructions (tests/m4f/main.c).
const CALIBRATION_INSTRUCTIONS: u64 = 2_000_000;
/// The emulator's wall-clock limit per run: a guest that faults or waits
/// forever would otherwise hang the test.
const QEMU_TIMEOUT: Duration = Duration::from_secs(600);

fn m4f_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("m4f")
}

/// Whether the tools run (and say which does not, failing under CI=true).
fn tools() -> bool {
    let what = "the Cortex-M4F runs under qemu";
    require(ARM_GCC, what) && require(QEMU, what)
}

/// newlib's include folder. Debian's arm-none-eabi-gcc finds its own
/// freestanding <stdint.h> before newlib's, and then newlib's <inttypes.h>
/// has no PRIx64; putting newlib's folder first gives the hosted headers.
fn newlib_include() -> PathBuf {
    let out = Command::new(ARM_GCC)
        .arg("-print-file-name=rdimon.specs")
        .output()
        .expect("run arm-none-eabi-gcc");
    let specs = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    // .../arm-none-eabi/lib/rdimon.specs -> .../arm-none-eabi/include
    specs
        .parent()
        .and_then(Path::parent)
        .map(|root| root.join("include"))
        .expect("rdimon.specs lies in <root>/lib")
}

/// The bare-metal ELF of `folder`'s solver (its -O2 object,
/// [`cortex_m4f_object`]) with tests/m4f/main.c (the harness plus counting),
/// warning-free under the C tests' flags.
fn build_c_elf(folder: &Path, name: &str, precision: Precision, elf: &Path) {
    let m4f = m4f_dir();
    let object = elf.with_extension("o");
    cortex_m4f_object(folder, name, precision, &object).unwrap_or_else(|e| panic!("{e}"));
    let output = Command::new(ARM_GCC)
        .arg("-isystem")
        .arg(newlib_include())
        .args(STRICT)
        .args(CORTEX_M4F_TARGET)
        .arg("-O2")
        .arg(harness_real(precision))
        .arg("--specs=rdimon.specs")
        .args(harness_defines(name))
        .arg("-I")
        .arg(&m4f)
        .arg("-I")
        .arg(folder)
        .arg("-T")
        .arg(m4f.join("link.ld"))
        .arg(m4f.join("startup.c"))
        .arg(m4f.join("main.c"))
        .arg(&object)
        .arg("-lm")
        .arg("-o")
        .arg(elf)
        .output()
        .expect("run arm-none-eabi-gcc");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() && stderr.trim().is_empty(),
        "{ARM_GCC} -O2 on {name}'s firmware ({}):\n{stderr}",
        output.status
    );
}

/// Run `elf` under qemu with semihosting arguments `args` (after the
/// program's name); its stdout, or an error naming the exit status and
/// stderr. Instructions are counted with `-icount shift=0`.
fn qemu(elf: &Path, args: &[&str]) -> Result<String, String> {
    // qemu's option syntax doubles a comma inside a value.
    let mut semihosting = String::from("enable=on,target=native,arg=m4f");
    for a in args {
        semihosting.push_str(",arg=");
        semihosting.push_str(&a.replace(',', ",,"));
    }
    let mut child = Command::new(QEMU)
        .args(["-M", "mps2-an386", "-display", "none", "-serial", "null"])
        .args(["-monitor", "none", "-icount", "shift=0"])
        .arg("-semihosting-config")
        .arg(&semihosting)
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {QEMU}: {e}"))?;
    let mut stdout = child.stdout.take().expect("piped stdout");
    let mut stderr = child.stderr.take().expect("piped stderr");
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        stderr.read_to_string(&mut s).map(|_| s)
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if started.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "{} under {QEMU}: no exit after {QEMU_TIMEOUT:?}",
                elf.display()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = out
        .join()
        .expect("stdout reader")
        .map_err(|e| e.to_string())?;
    let stderr = err
        .join()
        .expect("stderr reader")
        .map_err(|e| e.to_string())?;
    if !status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "{} under {QEMU} exited with {status}:\n{stderr}",
            elf.display()
        ));
    }
    Ok(stdout)
}

/// Write `text` to `dir/file` and return the path as a string for qemu.
fn input_file(dir: &Path, file: &str, text: &str) -> String {
    let path = dir.join(file);
    std::fs::write(&path, text).expect("write the qemu input");
    path.to_str().expect("a UTF-8 scratch path").to_string()
}

/// The counting mode's answers: the calibration ticks, then per solve its
/// ticks and status code.
fn parse_counts(stdout: &str) -> (u64, Vec<(u64, i32)>) {
    let mut calibration = None;
    let mut solves = Vec::new();
    for line in stdout.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["K", ticks] => calibration = ticks.parse().ok(),
            ["C", ticks, code] => solves.push((
                ticks.parse().expect("C ticks"),
                code.parse().expect("C code"),
            )),
            _ => panic!("unexpected counting line {line:?}"),
        }
    }
    (calibration.expect("a K line"), solves)
}

/// Instructions per solve on the Cortex-M4F of a closed loop's
/// warm-started solves (the first, from a cold start, left out).
struct Count {
    mean: f64,
    max: u64,
    /// Divisions and square roots per warm-started solve (the interpreter's
    /// count on the same solves): VDIV.F32 and VSQRT.F32 take 14 cycles
    /// each on the Cortex-M4F, 13 more than the one an instruction is counted.
    divisions_and_roots: f64,
}

/// Extra cycles of one VDIV.F32 or VSQRT.F32 over the one counted (ARM
/// Cortex-M4 TRM, table 7-1: 14 cycles each).
const FPU_DIVIDE_EXTRA_CYCLES: f64 = 13.0;

/// One of the two firmware programs: the C harness (tests/m4f/main.c, one
/// ELF per model) or the Rust one (tests/m4f/rust, every model in one ELF).
/// The Rust one serves every model in f64 by its name and in f32 as
/// `<name>_f32`.
#[derive(Clone, Copy)]
enum Firmware<'a> {
    C(&'a Path, Precision),
    Rust(&'a Path, Precision),
}

impl Firmware<'_> {
    fn precision(self) -> Precision {
        match self {
            Firmware::C(_, precision) | Firmware::Rust(_, precision) => precision,
        }
    }

    /// Run it on the commands in `file` (counting them when `count`).
    fn run(self, name: &str, file: &str, count: bool) -> Result<String, String> {
        let mode: &[&str] = if count { &["count"] } else { &[] };
        match self {
            Firmware::C(elf, _) => qemu(elf, &[&[file], mode].concat()),
            Firmware::Rust(elf, precision) => {
                let model = match precision {
                    Precision::F64 => name.to_string(),
                    Precision::F32 => format!("{name}_f32"),
                };
                qemu(elf, &[&[model.as_str(), file], mode].concat())
            }
        }
    }
}

fn count_instructions(firmware: Firmware, dir: &Path, name: &str) -> Count {
    let problem = load_model(name);
    let iterations = problem.settings.iterations as u32;
    let steps: Vec<Step> = counted_loop(&problem)
        .into_iter()
        .map(|params| Step::Solve {
            params,
            iterations,
            step_by_step: false,
        })
        .collect();
    let divisions_and_roots = divisions_and_roots(&problem, &steps);
    let text = format!("K\n{}K\n", stdin_text(&problem, &steps));
    let file = input_file(dir, &format!("{name}-count.txt"), &text);
    let stdout = firmware
        .run(name, &file, true)
        .unwrap_or_else(|e| panic!("{e}"));
    let (calibration, solves) = parse_counts(&stdout);
    // The loop, plus the few instructions of the two clock reads, within
    // one tick.
    let expected = CALIBRATION_INSTRUCTIONS / INSTRUCTIONS_PER_TICK;
    assert!(
        (expected..=expected + 1).contains(&calibration),
        "{name}: {calibration} SysTick ticks for the calibration loop, expected {expected} \
         (one per {INSTRUCTIONS_PER_TICK} instructions)"
    );
    assert_eq!(solves.len(), COUNTED_STEPS + 1, "{name}: solves counted");
    let warm: Vec<u64> = solves[1..]
        .iter()
        .map(|&(ticks, _)| ticks * INSTRUCTIONS_PER_TICK)
        .collect();
    Count {
        mean: warm.iter().sum::<u64>() as f64 / warm.len() as f64,
        max: *warm.iter().max().expect("counted solves"),
        divisions_and_roots,
    }
}

/// Mean divisions plus square roots of the warm-started solves of `steps`
/// (the first solve left out), run by the interpreter.
fn divisions_and_roots(problem: &fastmpc_codegen::Problem, steps: &[Step]) -> f64 {
    let program = fastmpc_codegen::pipeline::load(
        fastmpc_tests::model_path(&problem.name),
        Default::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .program;
    let mut m: Machine<f32> = Machine::zeroed(&program).expect("a valid description");
    let mut counted = Vec::new();
    for step in steps {
        if let Step::Solve {
            params, iterations, ..
        } = step
        {
            let before = m.executed;
            let values = param_values(problem, params);
            m.run(
                &program,
                program.layout.solve,
                &values,
                *iterations as usize,
            );
            counted.push(
                (m.executed.divisions - before.divisions)
                    + (m.executed.square_roots - before.square_roots),
            );
        }
    }
    counted[1..].iter().sum::<u64>() as f64 / (counted.len() - 1) as f64
}

/// The emitted C in `precision` on the emulated Cortex-M4F answers a seeded
/// session of every shipped model (resets, warm starts, step-by-step solves,
/// 0 to 12 iterations, target states) as the host's gcc build does, bit for
/// bit; and its instructions per warm-started closed-loop solve are printed.
fn c_on_cortex_m4f(precision: Precision) {
    if !tools() {
        return;
    }
    let dir = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        &format!("m4f-c-{}", precision.name()),
    );
    print_table_head(precision);
    let mut rows = Vec::new();
    for name in CROSS_MODELS {
        let problem = load_model(name);
        let folder = emit_model_as(name, &dir, precision, name);
        let host = dir.join(format!("{name}-host"));
        compile_harness(
            "gcc",
            &folder,
            name,
            &["-O2", harness_real(precision)],
            &host,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let elf = dir.join(format!("{name}.elf"));
        build_c_elf(&folder, name, precision, &elf);

        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let text = stdin_text(&problem, &steps);
        let expected = parse_answers(&run(&host, None, &text).unwrap_or_else(|e| panic!("{e}")));
        rows.push(check_and_count(
            Firmware::C(&elf, precision),
            &dir,
            name,
            &text,
            &expected,
        ));
    }
    write_counts("c", precision, "arm-none-eabi-gcc -O2", rows);
}

#[test]
fn c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    c_on_cortex_m4f(Precision::F64);
}

#[test]
fn f32_c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    c_on_cortex_m4f(Precision::F32);
}

fn print_table_head(precision: Precision) {
    println!(
        "| solver ({}) | instructions per solve (mean, max) | divisions + roots | estimate at 168 MHz |",
        precision.name()
    );
    println!("|---|---:|---:|---:|");
}

/// `firmware` answers the commands `text` as `expected` (the host's build)
/// does, bit for bit; then its instructions per solve are counted and
/// printed as a row of the table.
fn check_and_count(
    firmware: Firmware,
    dir: &Path,
    name: &str,
    text: &str,
    expected: &[Answer],
) -> serde_json::Value {
    let file = input_file(dir, &format!("{name}-session.txt"), text);
    let got = parse_answers(
        &firmware
            .run(name, &file, false)
            .unwrap_or_else(|e| panic!("{e}")),
    );
    if let Some(difference) = bit_difference(&got, expected) {
        panic!("{name}: Cortex-M4F vs the host: {difference}");
    }
    let count = count_instructions(firmware, dir, name);
    // In f32 a division or root is one FPU instruction of 14 cycles; in f64
    // it is a software routine whose instructions are counted already.
    let extra = match firmware.precision() {
        Precision::F64 => 0.0,
        Precision::F32 => FPU_DIVIDE_EXTRA_CYCLES * count.divisions_and_roots,
    };
    let estimate_ms = (count.mean + extra) / 168e3;
    println!(
        "| `{name}` | {:.0}, {} | {:.0} | {estimate_ms:.2} ms |",
        count.mean, count.max, count.divisions_and_roots,
    );
    serde_json::json!({
        "solver": name,
        "mean_instructions": count.mean,
        "max_instructions": count.max,
        "divisions_and_roots": count.divisions_and_roots,
        "estimate_ms_at_168_mhz": estimate_ms,
    })
}

/// Writes one test's rows as `target/measurements/m4f-<language>-<precision>.json`
/// (each test its own file, so tests running side by side do not share one).
fn write_counts(language: &str, precision: Precision, options: &str, rows: Vec<serde_json::Value>) {
    let dir = target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&dir).expect("create target/measurements");
    let file = dir.join(format!("m4f-{language}-{}.json", precision.name()));
    let json = serde_json::json!({
        "language": language,
        "precision": precision.name(),
        "options": options,
        "machine": "qemu-system-arm -M mps2-an386 -icount shift=0",
        "counted_steps": COUNTED_STEPS,
        "fpu_divide_extra_cycles": FPU_DIVIDE_EXTRA_CYCLES,
        "rows": rows,
    });
    let text = serde_json::to_string_pretty(&json).expect("JSON");
    std::fs::write(&file, text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

const RUST_TARGET: &str = "thumbv7em-none-eabihf";

/// `cargo build --release -p fastmpc-m4f --target thumbv7em-none-eabihf`:
/// the firmware with every shipped model's generated Rust module. Returns
/// private copies (under `scratch`, named by `who`) of the ELF and of the
/// `fastmpc-generated` library it was linked with (cargo's own report of its
/// artifacts, fresh or built).
fn build_rust_firmware(who: &str) -> (PathBuf, PathBuf) {
    let _cargo = nested_cargo();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = target_dir(env!("CARGO_TARGET_TMPDIR"));
    let output = Command::new(cargo)
        .args([
            "build",
            "--release",
            "--quiet",
            "--message-format=json",
            "-p",
            "fastmpc-m4f",
            "--target",
            RUST_TARGET,
        ])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .env("CARGO_TARGET_DIR", &target)
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo");
    assert!(
        output.status.success(),
        "cargo build of the Cortex-M4F firmware: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let library = String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .filter(|m| {
            m["reason"] == "compiler-artifact" && m["target"]["name"] == "fastmpc_generated"
        })
        .flat_map(|m| {
            m["filenames"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|f| f.as_str().map(PathBuf::from))
                .collect::<Vec<_>>()
        })
        .find(|f| f.extension().is_some_and(|x| x == "rlib"))
        .expect("cargo reports the fastmpc-generated library it linked");
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), &format!("m4f-rust-{who}"));
    (
        private_copy(
            &target.join(RUST_TARGET).join("release/fastmpc-m4f"),
            &dir,
            "fastmpc-m4f",
        ),
        private_copy(&library, &dir, "libfastmpc_generated.rlib"),
    )
}

/// The generated no_std Rust in `precision` on the emulated Cortex-M4F
/// answers a seeded session of every shipped model as the generated Rust on
/// the host does, bit for bit; its instructions per warm-started
/// closed-loop solve are printed.
fn rust_on_cortex_m4f(precision: Precision) {
    if !(require(QEMU, "the Rust firmware under qemu")
        && rust_target_installed(RUST_TARGET, "the Rust firmware"))
    {
        return;
    }
    let dir = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        &format!("m4f-rust-{}", precision.name()),
    );
    let (elf, _) = build_rust_firmware(&format!("{precision:?}"));
    let firmware = Firmware::Rust(&elf, precision);
    print_table_head(precision);
    let mut rows = Vec::new();
    for name in CROSS_MODELS {
        let problem = load_model(name);
        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let expected = rust_answers_in(&problem, &steps, precision);
        rows.push(check_and_count(
            firmware,
            &dir,
            name,
            &stdin_text(&problem, &steps),
            &expected,
        ));
    }
    write_counts(
        "rust",
        precision,
        "cargo build --release (opt-level 3)",
        rows,
    );
}

#[test]
fn rust_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    rust_on_cortex_m4f(Precision::F64);
}

#[test]
fn f32_rust_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    rust_on_cortex_m4f(Precision::F32);
}

/// The f32 Rust of every shipped model in the firmware's own build of
/// `fastmpc-generated` for thumbv7em-none-eabihf calls no soft-double
/// routine (`__aeabi_d*`): every call in the disassembly of the library
/// (`arm-none-eabi-objdump -dr`) is attributed to the function it is in,
/// and none of the `fastmpc_generated::f32::<model>` functions makes one.
/// The f64 modules do make them (every double operation is a routine on
/// this FPU), which shows the disassembly is read right.
#[test]
fn f32_rust_for_cortex_m4f_calls_no_soft_double() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    const OBJDUMP: &str = "arm-none-eabi-objdump";
    if !(require(OBJDUMP, "the soft-double check of the f32 Rust")
        && rust_target_installed(RUST_TARGET, "the Rust firmware"))
    {
        return;
    }
    let (_, library) = build_rust_firmware("soft-double");
    let output = Command::new(OBJDUMP)
        .args(["-d", "-r", "-C"])
        .arg(&library)
        .output()
        .expect("run arm-none-eabi-objdump");
    let text = String::from_utf8_lossy(&output.stdout);
    // (function, soft-double routine) for every call of one.
    let mut function = String::new();
    let mut calls: Vec<(String, String)> = Vec::new();
    for line in text.lines() {
        if let Some(name) = line
            .strip_suffix(">:")
            .and_then(|l| l.split_once(" <"))
            .map(|(_, name)| name)
        {
            function = name.to_string();
        } else if line.contains("R_ARM_THM_CALL")
            && let Some(callee) = line.split_whitespace().last()
            && callee.starts_with("__aeabi_d")
        {
            calls.push((function.clone(), callee.to_string()));
        }
    }
    for name in CROSS_MODELS {
        let f32_module = format!("fastmpc_generated::f32::{name}::");
        let f64_module = format!("fastmpc_generated::{name}::");
        assert!(
            text.contains(&format!("<{f32_module}Solver::solve>:")),
            "{name}: no f32 solve in {}",
            library.display()
        );
        let soft: Vec<&(String, String)> = calls
            .iter()
            .filter(|(f, _)| f.starts_with(&f32_module))
            .collect();
        assert!(soft.is_empty(), "{name} in f32: soft-double calls {soft:?}");
        assert!(
            calls.iter().any(|(f, _)| f.starts_with(&f64_module)),
            "{name} in f64: no soft-double call found; the disassembly is not read right"
        );
    }
}

// ---- tinympc-rs beside our solver ---------------------------------------------

/// The spec tinympc-rs is counted on: the Crazyflie T = 10 problem it ships
/// with (its examples/quadrotor.rs, our generated/models/crazyflie.toml).
const TINYMPC_MODEL: &str = "crazyflie";
/// tinympc-rs's ADMM penalty on it: the host bench's `QUADROTOR_RHO`
/// (runtime/bench/src/solvers/tinympc.rs says why 100, not its example's 1).
const TINYMPC_RHO: f64 = 100.0;
/// The iteration settings counted: its defaults (`None`: at most 50, the
/// tolerances 1e-2 checked every 5) and fixed counts (tolerances 0). 500
/// iterations of 13 solves are about 170 M instructions, well inside the
/// emulator's time.
const TINYMPC_SETTINGS: [Option<u32>; 3] = [None, Some(100), Some(500)];
/// Its defaults' most iterations (`Solver::new`'s `max_iter`) and the
/// iterations between its convergence checks (`do_check`).
const TINYMPC_MAX_ITERATIONS: u32 = 50;
const TINYMPC_CHECK_EVERY: u32 = 5;
/// The hard rows our f32 solver's plans must hold: the f32 rounding of the
/// boxes' bounds and of the plan, well under any real violation.
const HARD_ROW_TOLERANCE: f64 = 1e-5;

/// The closed loop every solver's instructions are counted on (the first
/// solve cold, the rest warm): its parameters, from the reference solver
/// driving the plant.
fn counted_loop(problem: &fastmpc_codegen::Problem) -> Vec<fastmpc_codegen::Params> {
    closed_loop(
        problem,
        0xc047 ^ problem.name.len() as u64,
        COUNTED_STEPS + 1,
    )
}

/// The largest violation of the spec's hard rows (every stage's, as
/// [`fastmpc_codegen::StructuredQp`] builds them from `params`) by the plan
/// `z = (du(0), x(1), du(1), ..., x(T))`; NaN counts as infinite. This is the
/// host's own check, independent of the firmware's.
fn hard_row_violation(
    problem: &fastmpc_codegen::Problem,
    params: &fastmpc_codegen::Params,
    z: &[f64],
) -> f64 {
    let qp = fastmpc_codegen::StructuredQp::new(problem, params);
    let mut worst: f64 = 0.0;
    for (k, stage) in qp.stages.iter().enumerate() {
        let block = &z[problem.stage_offset(k)..][..problem.stage_vars(k).len()];
        for row in stage.rows.iter().filter(|row| row.soft.is_none()) {
            let lhs: f64 = row.a.iter().zip(block).map(|(a, z)| a * z).sum();
            let excess = lhs - row.rhs;
            worst = worst.max(if excess.is_nan() {
                f64::INFINITY
            } else {
                excess
            });
        }
    }
    worst
}

/// z from the inputs u(0..T-1) and the states x(1..T) of a plan.
fn plan_z(problem: &fastmpc_codegen::Problem, inputs: &[f64], states: &[f64]) -> Vec<f64> {
    let (nx, nu) = (problem.nx(), problem.nu());
    let mut z = Vec::with_capacity(problem.nz());
    for k in 0..problem.horizon {
        z.extend_from_slice(&inputs[k * nu..][..nu]);
        z.extend_from_slice(&states[k * nx..][..nx]);
    }
    assert_eq!(z.len(), problem.nz(), "a plan of u(0..T-1) and x(1..T)");
    z
}

/// The per-variable boxes of the spec's hard rows, `(lower, upper)` of the
/// states (stage 1's rows on x(1)) and of the inputs (stage 0's on u(0)),
/// the same at every stage; a row a box cannot hold fails the test.
fn tinympc_boxes(
    problem: &fastmpc_codegen::Problem,
    params: &fastmpc_codegen::Params,
) -> [Vec<f64>; 4] {
    let (nx, nu) = (problem.nx(), problem.nu());
    let qp = fastmpc_codegen::StructuredQp::new(problem, params);
    let mut x = (vec![f64::NEG_INFINITY; nx], vec![f64::INFINITY; nx]);
    let mut u = (vec![f64::NEG_INFINITY; nu], vec![f64::INFINITY; nu]);
    let mut tighten = |stage: usize, states: bool| {
        for row in &qp.stages[stage].rows {
            assert!(row.soft.is_none(), "tinympc-rs: its boxes are hard");
            let terms: Vec<(usize, f64)> = row
                .a
                .iter()
                .enumerate()
                .filter(|(_, a)| **a != 0.0)
                .map(|(i, a)| (i, *a))
                .collect();
            let [(i, c)] = terms[..] else {
                panic!("tinympc-rs: a row of stage {stage} is not a box on one variable");
            };
            let (bounds, i) = match (states, i < nx) {
                (true, true) => (&mut x, i),
                // Stage 1's rows on u(1) repeat stage 0's.
                (true, false) => continue,
                (false, _) => (&mut u, i),
            };
            if c > 0.0 {
                bounds.1[i] = bounds.1[i].min(row.rhs / c);
            } else {
                bounds.0[i] = bounds.0[i].max(row.rhs / c);
            }
        }
    };
    tighten(1, true);
    tighten(0, false);
    [x.0, x.1, u.0, u.1]
}

fn hex(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

fn unhex(word: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(word, 16).unwrap_or_else(|e| panic!("{word:?}: {e}")))
}

/// One tinympc-rs solve as the firmware answered it.
struct TinySolve {
    instructions: u64,
    iterations: u32,
    converged: bool,
    /// The firmware's own violation of its boxes, in f32.
    device_violation: f64,
    inputs: Vec<f64>,
    states: Vec<f64>,
}

/// The firmware's answers to the tinympc commands: the calibration ticks,
/// the Riccati cache's instructions, the solves in order.
fn parse_tinympc(
    stdout: &str,
    problem: &fastmpc_codegen::Problem,
) -> (Vec<u64>, u64, Vec<TinySolve>) {
    let (nx, nu, t) = (problem.nx(), problem.nu(), problem.horizon);
    let (mut calibrations, mut cache, mut solves) = (Vec::new(), None, Vec::new());
    for line in stdout.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["K", ticks] => calibrations.push(ticks.parse().expect("K ticks")),
            ["P", ticks] => {
                cache = Some(ticks.parse::<u64>().expect("P ticks") * INSTRUCTIONS_PER_TICK)
            }
            ["C", ticks, iterations, converged, violation, plan @ ..] => {
                assert_eq!(plan.len(), t * (nu + nx), "a plan's values in {line:?}");
                let plan: Vec<f64> = plan.iter().map(|w| unhex(w)).collect();
                solves.push(TinySolve {
                    instructions: ticks.parse::<u64>().expect("C ticks") * INSTRUCTIONS_PER_TICK,
                    iterations: iterations.parse().expect("C iterations"),
                    converged: *converged == "1",
                    device_violation: unhex(violation),
                    inputs: plan[..t * nu].to_vec(),
                    states: plan[t * nu..].to_vec(),
                });
            }
            _ => panic!("unexpected tinympc line {line:?}"),
        }
    }
    (calibrations, cache.expect("a P line"), solves)
}

/// `(mean, max)` of the warm solves (the first of each loop, cold, left out).
fn warm_mean_max(values: impl Iterator<Item = u64>) -> (f64, u64) {
    let warm: Vec<u64> = values.skip(1).collect();
    (
        warm.iter().sum::<u64>() as f64 / warm.len() as f64,
        *warm.iter().max().expect("warm solves"),
    )
}

/// tinympc-rs 0.2 on the emulated Cortex-M4F beside our f32 Rust solver of
/// the same Crazyflie problem (T = 10), both in the same firmware build and
/// counted the same way (SysTick ticks inside the solve alone) on the same
/// closed loop: its own defaults and fixed iteration counts, with each
/// plan's largest violation of the spec's hard rows. Checks that our plans
/// hold every hard row, that the firmware's violation of tinympc-rs's plans
/// is the host's independent one, that every count is positive and every
/// solve ran the iterations its setting allows; reports the instructions
/// and their ratio to ours (no timing is asserted). Writes
/// `target/measurements/m4f-tinympc.json`, its own file: its rows (a
/// foreign solver, iteration settings, violations) are not the per-build
/// rows of `m4f-<language>-<precision>.json`, and each test writes its own.
fn tinympc_beside_ours() {
    if !(require(QEMU, "tinympc-rs on the Cortex-M4F under qemu")
        && rust_target_installed(RUST_TARGET, "the Rust firmware"))
    {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "m4f-tinympc");
    let (elf, _) = build_rust_firmware("tinympc");
    let problem = load_model(TINYMPC_MODEL);
    let (nx, nu, t) = (problem.nx(), problem.nu(), problem.horizon);
    assert_eq!(
        (nx, nu, t),
        (12, 4, 10),
        "tests/m4f/rust/src/tinympc.rs is built for the Crazyflie at T = 10"
    );
    let params = counted_loop(&problem);

    // Ours: its count (as `count_instructions` makes it for the table) and
    // its plans on the same loop.
    let ours = Firmware::Rust(&elf, Precision::F32);
    let count = count_instructions(ours, &dir, TINYMPC_MODEL);
    let iterations = problem.settings.iterations as u32;
    let steps: Vec<Step> = params
        .iter()
        .map(|p| Step::Solve {
            params: p.clone(),
            iterations,
            step_by_step: false,
        })
        .collect();
    let file = input_file(
        dir.as_path(),
        "ours-plans.txt",
        &stdin_text(&problem, &steps),
    );
    let answers = parse_answers(
        &ours
            .run(TINYMPC_MODEL, &file, false)
            .unwrap_or_else(|e| panic!("{e}")),
    );
    assert_eq!(answers.len(), params.len(), "our plans");
    let mut ours_violation: f64 = 0.0;
    for (step, (answer, p)) in answers.iter().zip(&params).enumerate() {
        let Answer::Solve(outcome) = answer else {
            panic!("step {step}: not a solve's answer");
        };
        // Residuals and gap bound (4), the first input, then the plan.
        let inputs = &outcome.values[4 + nu..][..t * nu];
        let states = &outcome.values[4 + nu + t * nu..][..t * nx];
        let v = hard_row_violation(&problem, p, &plan_z(&problem, inputs, states));
        assert!(
            v <= HARD_ROW_TOLERANCE,
            "our f32 {TINYMPC_MODEL} at step {step}: a hard row broken by {v:.3e}"
        );
        ours_violation = ours_violation.max(v);
    }

    // tinympc-rs: the spec's model, weights and boxes, each setting from a
    // cold start on the same loop.
    let [x_lower, x_upper, u_lower, u_upper] = tinympc_boxes(&problem, &params[0]);
    for p in &params[1..] {
        assert_eq!(
            tinympc_boxes(&problem, p),
            [
                x_lower.clone(),
                x_upper.clone(),
                u_lower.clone(),
                u_upper.clone()
            ],
            "the boxes do not move along the loop"
        );
    }
    let mut text = String::from("K\nP");
    let matrices = [&problem.model.a, &problem.model.b, &problem.q, &problem.r];
    let numbers =
        std::iter::once(TINYMPC_RHO)
            .chain(matrices.into_iter().flat_map(|m| {
                (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)]))
            }))
            .chain(
                [&x_lower, &x_upper, &u_lower, &u_upper]
                    .into_iter()
                    .flatten()
                    .copied(),
            );
    for v in numbers {
        text.push(' ');
        text.push_str(&hex(v));
    }
    text.push('\n');
    for setting in TINYMPC_SETTINGS {
        match setting {
            None => text.push_str("R default\n"),
            Some(n) => text.push_str(&format!("R {n}\n")),
        }
        for p in &params {
            text.push('S');
            for v in p.x0.iter().chain(p.target.iter()) {
                text.push(' ');
                text.push_str(&hex(*v));
            }
            text.push('\n');
        }
    }
    text.push_str("K\n");
    let file = input_file(dir.as_path(), "tinympc.txt", &text);
    let stdout = qemu(&elf, &["tinympc", file.as_str()]).unwrap_or_else(|e| panic!("{e}"));
    let (calibrations, cache_instructions, solves) = parse_tinympc(&stdout, &problem);
    let expected = CALIBRATION_INSTRUCTIONS / INSTRUCTIONS_PER_TICK;
    assert!(
        calibrations.len() == 2
            && calibrations
                .iter()
                .all(|c| (expected..=expected + 1).contains(c)),
        "tinympc: SysTick ticks of the calibration loops {calibrations:?}, expected {expected}"
    );
    assert!(
        cache_instructions > 0,
        "the Riccati cache took no instructions"
    );
    assert_eq!(
        solves.len(),
        TINYMPC_SETTINGS.len() * params.len(),
        "tinympc solves"
    );

    println!(
        "| solver (`{TINYMPC_MODEL}`, f32, Cortex-M4F) | iterations (mean, max) | instructions per solve (mean, max) | over ours | largest hard-row violation |"
    );
    println!("|---|---:|---:|---:|---:|");
    println!(
        "| ours (Rust, {iterations} Newton iterations) | {iterations}, {iterations} | {:.0}, {} | 1.00 | {ours_violation:.1e} |",
        count.mean, count.max
    );
    let mut rows = Vec::new();
    for (setting, solves) in TINYMPC_SETTINGS.iter().zip(solves.chunks(params.len())) {
        let label = match setting {
            None => "tinympc-rs 0.2 (defaults)".to_string(),
            Some(n) => format!("tinympc-rs 0.2 ({n} iterations)"),
        };
        let mut violation: f64 = 0.0;
        for (step, (s, p)) in solves.iter().zip(&params).enumerate() {
            assert!(
                s.instructions > 0,
                "{label} at step {step}: no instructions counted"
            );
            match setting {
                Some(n) => assert!(
                    s.iterations == *n && !s.converged,
                    "{label} at step {step}: {} iterations (converged: {}), set to exactly {n}",
                    s.iterations,
                    s.converged
                ),
                // It checks before counting the iteration: it stops after
                // 1, 6, 11, ... or at the most.
                None => assert!(
                    if s.converged {
                        s.iterations % TINYMPC_CHECK_EVERY == 1
                            && s.iterations <= TINYMPC_MAX_ITERATIONS
                    } else {
                        s.iterations == TINYMPC_MAX_ITERATIONS
                    },
                    "{label} at step {step}: {} iterations (converged: {})",
                    s.iterations,
                    s.converged
                ),
            }
            let host = hard_row_violation(&problem, p, &plan_z(&problem, &s.inputs, &s.states));
            let device = s.device_violation;
            assert!(
                host.is_finite() && (host.max(0.0) - device).abs() <= 1e-6 * (1.0 + host.abs()),
                "{label} at step {step}: the host's violation {host:e} of the spec's hard rows, \
                 the firmware's of its boxes {device:e}"
            );
            violation = violation.max(host);
        }
        let (mean, max) = warm_mean_max(solves.iter().map(|s| s.instructions));
        let (iterations_mean, iterations_max) =
            warm_mean_max(solves.iter().map(|s| u64::from(s.iterations)));
        let ratio = mean / count.mean;
        println!(
            "| {label} | {iterations_mean:.1}, {iterations_max} | {mean:.0}, {max} | {ratio:.2} | {violation:.1e} |"
        );
        rows.push(serde_json::json!({
            "solver": label,
            "max_iterations": setting.unwrap_or(TINYMPC_MAX_ITERATIONS),
            "fixed_iterations": setting.is_some(),
            "mean_iterations": iterations_mean,
            "max_iterations_run": iterations_max,
            "mean_instructions": mean,
            "max_instructions": max,
            "ratio_to_ours": ratio,
            "max_hard_row_violation": violation,
        }));
    }
    println!(
        "(the Riccati cache on the device at boot: {cache_instructions} instructions, not counted)"
    );

    let out = target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&out).expect("create target/measurements");
    let file = out.join("m4f-tinympc.json");
    let json = serde_json::json!({
        "comparison": "tinympc-rs",
        "model": TINYMPC_MODEL,
        "precision": "f32",
        "options": "cargo build --release (opt-level 3)",
        "machine": "qemu-system-arm -M mps2-an386 -icount shift=0",
        "counted_steps": COUNTED_STEPS,
        "rho": TINYMPC_RHO,
        "riccati_cache_instructions": cache_instructions,
        "ours": {
            "solver": format!("{TINYMPC_MODEL}_f32"),
            "iterations": iterations,
            "mean_instructions": count.mean,
            "max_instructions": count.max,
            "max_hard_row_violation": ours_violation,
        },
        "rows": rows,
    });
    let text = serde_json::to_string_pretty(&json).expect("JSON");
    std::fs::write(&file, text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

#[test]
fn tinympc_rs_on_cortex_m4f_beside_ours_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    tinympc_beside_ours();
}
