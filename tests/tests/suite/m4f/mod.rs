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
//! The f32 C also fused (`fma = true`, `m4f-c-f32-fma.json`), equal to the
//! host's fused build bit for bit, and its objects checked to hold VFMA.F32
//! and no `fmaf` call. And where a warm solve's instructions go: for the
//! solvers of [`PHASE_MODELS`] in f32 (C, fused C, Rust) qemu's
//! instruction-by-instruction trace, mapped through a line table to the
//! description's sections and phases (start, the Newton system and
//! factorisation, step, line search, finish) and to kinds of instruction
//! ([`phase_study`]), printed and written as the row's `phases`.
//!
//! A missing tool is reported in one line and skips the test, except under
//! CI=true, where it fails (`.ci/run` installs them).
//! They run with FASTMPC_FULL_TESTS=1 (as `.ci/run` does) and are skipped,
//! in one line, without it ([`fastmpc_tests::firmware_studies`]).

use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fastmpc_codegen::describe::Options;
use fastmpc_codegen::describe::interp::{Machine, param_values};
use fastmpc_codegen::spec::problem::Precision;
use fastmpc_tests::c::*;
use fastmpc_tests::{CROSS_MODELS, closed_loop, load_model};

mod phases;
mod tinympc;
use phases::*;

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
///
/// `extra` goes to both compilations: `-g` for the per-phase study, which
/// maps the traced instructions to the solver's lines ([`phase_study`]).
fn build_c_elf(folder: &Path, name: &str, precision: Precision, extra: &[&str], elf: &Path) {
    let m4f = m4f_dir();
    let object = elf.with_extension("o");
    cortex_m4f_object_with(folder, name, precision, extra, &object)
        .unwrap_or_else(|e| panic!("{e}"));
    let output = Command::new(ARM_GCC)
        .arg("-isystem")
        .arg(newlib_include())
        .args(STRICT)
        .args(CORTEX_M4F_TARGET)
        .arg("-O2")
        .args(extra)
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
    let (stdout, stderr, status) = qemu_run(elf, args, &[], |mut stderr| {
        let mut s = String::new();
        stderr.read_to_string(&mut s).map(|_| s)
    })?;
    if !status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "{} under {QEMU} exited with {status}:\n{stderr}",
            elf.display()
        ));
    }
    Ok(stdout)
}

/// Run `elf` under qemu (as [`qemu`], with the options `extra` besides)
/// while `on_stderr` reads its stderr: its stdout, what `on_stderr` made
/// of stderr, and the exit status.
fn qemu_run<T: Send + 'static>(
    elf: &Path,
    args: &[&str],
    extra: &[&str],
    on_stderr: impl FnOnce(std::process::ChildStderr) -> std::io::Result<T> + Send + 'static,
) -> Result<(String, T, std::process::ExitStatus), String> {
    // qemu's option syntax doubles a comma inside a value.
    let mut semihosting = String::from("enable=on,target=native,arg=m4f");
    for a in args {
        semihosting.push_str(",arg=");
        semihosting.push_str(&a.replace(',', ",,"));
    }
    let mut child = Command::new(QEMU)
        .args(["-M", "mps2-an386", "-display", "none", "-serial", "null"])
        .args(["-monitor", "none", "-icount", "shift=0"])
        .args(extra)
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
    let stderr = child.stderr.take().expect("piped stderr");
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let err = std::thread::spawn(move || on_stderr(stderr));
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
    Ok((stdout, stderr, status))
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
    /// Each warm solve's instructions, in the loop's order.
    warm: Vec<u64>,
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

    fn elf(&self) -> &Path {
        match self {
            Firmware::C(elf, _) | Firmware::Rust(elf, _) => elf,
        }
    }

    /// The semihosting arguments that run it on the commands in `file`
    /// (counting them when `count`).
    fn args(self, name: &str, file: &str, count: bool) -> Vec<String> {
        let mut args = Vec::new();
        if let Firmware::Rust(_, precision) = self {
            args.push(match precision {
                Precision::F64 => name.to_string(),
                Precision::F32 => format!("{name}_f32"),
            });
        }
        args.push(file.to_string());
        if count {
            args.push("count".to_string());
        }
        args
    }

    /// Run it on the commands in `file` (counting them when `count`).
    fn run(self, name: &str, file: &str, count: bool) -> Result<String, String> {
        let args = self.args(name, file, count);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        qemu(self.elf(), &args)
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
        warm,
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

/// The emitted C in `precision` on the emulated Cortex-M4F answers a seeded
/// session of every shipped model (resets, warm starts, step-by-step solves,
/// 0 to 12 iterations, target states) as the host's gcc build does, bit for
/// bit; and its instructions per warm-started closed-loop solve are printed.
///
/// With `fma` the C is emitted fused (`Options::fma`): each product used
/// once by an addition is one C99 `fmaf`, which arm-none-eabi-gcc makes one
/// VFMA.F32 and the host's glibc rounds correctly, so the two still agree
/// bit for bit ([`fused_f32_c_for_cortex_m4f_is_vfma`] checks the
/// instructions). In f32 the solvers of [`PHASE_MODELS`] are also counted
/// per phase ([`phase_study`]).
fn c_on_cortex_m4f(precision: Precision, fma: bool) {
    if !tools() {
        return;
    }
    let variant = if fma { "-fma" } else { "" };
    let dir = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        &format!("m4f-c-{}{variant}", precision.name()),
    );
    print_table_head(precision);
    let mut rows = Vec::new();
    let mut counted = Vec::new();
    for name in CROSS_MODELS {
        let problem = load_model(name);
        let folder = emit_c(name, &dir, precision, fma);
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
        build_c_elf(&folder, name, precision, &[], &elf);

        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let text = stdin_text(&problem, &steps);
        let expected = parse_answers(&run(&host, None, &text).unwrap_or_else(|e| panic!("{e}")));
        let (row, count) =
            check_and_count(Firmware::C(&elf, precision), &dir, name, &text, &expected);
        rows.push(row);
        counted.push((folder, count));
    }
    if precision == Precision::F32 {
        let label = if fma { "C, fused" } else { "C" };
        for (row, (folder, count)) in rows.iter_mut().zip(&counted) {
            let name = row["solver"].as_str().expect("a row's solver").to_string();
            if !PHASE_MODELS.contains(&name.as_str()) {
                continue;
            }
            let elf = dir.join(format!("{name}-lines.elf"));
            build_c_elf(folder, &name, precision, &["-g"], &elf);
            same_code(&dir.join(format!("{name}.o")), &elf.with_extension("o"));
            let source = folder.join(format!("{name}.c"));
            let firmware = Firmware::C(&elf, precision);
            row["phases"] = phase_study(firmware, &dir, &name, label, count, Source::C(&source));
        }
    }
    let options = if fma {
        "arm-none-eabi-gcc -O2, fma = true"
    } else {
        "arm-none-eabi-gcc -O2"
    };
    write_counts(
        &format!("c-{}{variant}", precision.name()),
        precision,
        options,
        rows,
    );
}

/// `name`'s C in `precision` (fused with `fma`) in `dir/<name>/`.
fn emit_c(name: &str, dir: &Path, precision: Precision, fma: bool) -> PathBuf {
    if fma {
        let options = Options {
            precision: Some(precision),
            fma: Some(true),
            ..Options::default()
        };
        emit_model_with(name, dir, options)
    } else {
        emit_model_as(name, dir, precision, name)
    }
}

#[test]
fn c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    c_on_cortex_m4f(Precision::F64, false);
}

#[test]
fn f32_c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    c_on_cortex_m4f(Precision::F32, false);
}

#[test]
fn fused_f32_c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    c_on_cortex_m4f(Precision::F32, true);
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
) -> (serde_json::Value, Count) {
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
    let row = serde_json::json!({
        "solver": name,
        "mean_instructions": count.mean,
        "max_instructions": count.max,
        "divisions_and_roots": count.divisions_and_roots,
        "estimate_ms_at_168_mhz": estimate_ms,
    });
    (row, count)
}

/// Writes one test's rows as `target/measurements/m4f-<build>.json`, `build`
/// being `<language>-<precision>` or, for the fused C, `c-f32-fma`: each test
/// its own file, so tests running side by side do not share one, and the
/// fused C a file of its own rather than rows with an `fma` field in the
/// unfused one, because it is its own test (run alone, it must not leave
/// the unfused file half-written or stale) and the rows keep one schema.
fn write_counts(build: &str, precision: Precision, options: &str, rows: Vec<serde_json::Value>) {
    let dir = target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&dir).expect("create target/measurements");
    let file = dir.join(format!("m4f-{build}.json"));
    let language = build.split('-').next().expect("a language");
    let json = serde_json::json!({
        "language": language,
        "fma": build.ends_with("-fma"),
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
    build_rust_firmware_in(who, false)
}

/// [`build_rust_firmware`], with `lines` the build with line tables
/// (`CARGO_PROFILE_RELEASE_DEBUG=line-tables-only`) that [`phase_study`]
/// maps instructions to the generated source with, in a target folder of
/// its own (`target/m4f-lines`: the profile is another build of every
/// crate, which would otherwise replace the plain one each time).
fn build_rust_firmware_in(who: &str, lines: bool) -> (PathBuf, PathBuf) {
    let _cargo = nested_cargo();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut target = target_dir(env!("CARGO_TARGET_TMPDIR"));
    let mut command = Command::new(cargo);
    if lines {
        target = target.join("m4f-lines");
        command.env("CARGO_PROFILE_RELEASE_DEBUG", "line-tables-only");
    }
    let output = command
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
    let mut counts = Vec::new();
    for name in CROSS_MODELS {
        let problem = load_model(name);
        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let expected = rust_answers_in(&problem, &steps, precision);
        let (row, count) = check_and_count(
            firmware,
            &dir,
            name,
            &stdin_text(&problem, &steps),
            &expected,
        );
        rows.push(row);
        counts.push(count);
    }
    if precision == Precision::F32 {
        let (lines, _) = build_rust_firmware_in("lines", true);
        let lines = Firmware::Rust(&lines, precision);
        for (row, count) in rows.iter_mut().zip(&counts) {
            let name = row["solver"].as_str().expect("a row's solver").to_string();
            if !PHASE_MODELS.contains(&name.as_str()) {
                continue;
            }
            let module = Source::Rust(format!("/f32/{name}.rs"));
            row["phases"] = phase_study(lines, &dir, &name, "Rust", count, module);
        }
    }
    write_counts(
        &format!("rust-{}", precision.name()),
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

// ---- the fused C's instructions ------------------------------------------------

const OBJDUMP: &str = "arm-none-eabi-objdump";

/// The fused multiply-adds of the FPv4-SP: VFMA, VFMS, VFNMA and VFNMS
/// (.F32), each one rounding.
const FUSED_MNEMONICS: [&str; 4] = ["vfma", "vfms", "vfnma", "vfnms"];

/// `arm-none-eabi-objdump -d -r` of `object`.
fn disassembly(object: &Path) -> String {
    let output = Command::new(OBJDUMP)
        .args(["-d", "-r", "--no-show-raw-insn"])
        .arg(object)
        .output()
        .expect("run arm-none-eabi-objdump");
    assert!(
        output.status.success(),
        "{OBJDUMP} -d -r {}: {}",
        object.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The instructions of a disassembly: `(address, mnemonic)` of each line
/// `  addr:\tmnemonic\toperands` (objdump without the raw bytes).
fn instructions(text: &str) -> impl Iterator<Item = (u32, &str)> {
    text.lines().filter_map(|line| {
        let (address, rest) = line.split_once(":\t")?;
        let address = u32::from_str_radix(address.trim(), 16).ok()?;
        let mnemonic = rest.split_whitespace().next()?;
        Some((address, mnemonic))
    })
}

/// The fused f32 C of every shipped model, compiled for the Cortex-M4F as
/// the firmware links it ([`cortex_m4f_object`], the C tests' flags with
/// `-ffp-contract=off`), holds VFMA.F32-family instructions and calls no
/// `fmaf`/`fma` (gcc makes C99's `fmaf` the instruction itself); the
/// unfused C holds none of them (`-ffp-contract=off` keeps `a * b + c` a
/// VMUL and a VADD), which shows the disassembly is read right.
#[test]
fn fused_f32_c_for_cortex_m4f_is_vfma() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    if !(require(ARM_GCC, "the fused C's instructions")
        && require(OBJDUMP, "the fused C's instructions"))
    {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "m4f-vfma");
    println!("| solver (f32 C) | fmaf in the source | fused instructions, fused C | unfused C |");
    println!("|---|---:|---:|---:|");
    for name in CROSS_MODELS {
        let mut fused_instructions = [0usize; 2];
        let mut in_source = 0;
        for fma in [false, true] {
            let tag = if fma { "fused" } else { "plain" };
            let folder = emit_c(name, &dir.join(tag), Precision::F32, fma);
            let object = dir.join(format!("{name}-{tag}.o"));
            cortex_m4f_object(&folder, name, Precision::F32, &object)
                .unwrap_or_else(|e| panic!("{e}"));
            let text = disassembly(&object);
            let fused = instructions(&text)
                .filter(|(_, m)| {
                    FUSED_MNEMONICS
                        .iter()
                        .any(|f| m.strip_prefix(f).is_some_and(|r| r.starts_with(".f32")))
                })
                .count();
            let calls: Vec<&str> = text
                .lines()
                .filter(|l| l.contains("R_ARM_THM_CALL") || l.contains("R_ARM_THM_JUMP24"))
                .filter_map(|l| l.split_whitespace().last())
                .filter(|callee| *callee == "fmaf" || *callee == "fma")
                .collect();
            assert!(calls.is_empty(), "{name} ({tag}): calls {calls:?}");
            if fma {
                let source = std::fs::read_to_string(folder.join(format!("{name}.c")))
                    .expect("the emitted C");
                in_source = source.matches("fmaf(").count();
                assert!(in_source > 0, "{name}: the fused C has no fmaf");
                assert!(
                    fused > 0,
                    "{name}: no VFMA-family instruction in the fused object"
                );
            } else {
                assert_eq!(fused, 0, "{name}: fused instructions in the unfused object");
            }
            fused_instructions[usize::from(fma)] = fused;
        }
        println!(
            "| `{name}` | {in_source} | {} | {} |",
            fused_instructions[1], fused_instructions[0]
        );
    }
}
