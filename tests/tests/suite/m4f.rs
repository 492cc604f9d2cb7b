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

// ---- where a solve's instructions go ----------------------------------------------

/// The solvers counted per phase, in f32 (the C, the fused C, the Rust): the
/// Crazyflie, whose f32 Rust is the one compared with tinympc-rs. A trace
/// is about 6 M lines of qemu's log per build (13 solves); every model
/// would be about ten times that.
const PHASE_MODELS: &[&str] = &["crazyflie"];

/// Which source file is the solver's in a line table, and where to read it.
enum Source<'a> {
    /// The emitted C file: its name (the cached object may have been
    /// compiled in another folder with the same contents), read here.
    C(&'a Path),
    /// The generated Rust module: the path in the line table ends so.
    Rust(String),
}

impl Source<'_> {
    fn matches(&self, file: &str) -> bool {
        match self {
            Source::C(path) => Path::new(file).file_name() == path.file_name(),
            Source::Rust(tail) => file.ends_with(tail.as_str()),
        }
    }
}

/// Each line's function and section in the solver's source: the function
/// the line is in and the last section comment before it in that function
/// (the description's comments, which name each equation: `/* ... */` in C,
/// `// ...` in Rust; doc comments are not sections).
fn source_sections(text: &str) -> Vec<(String, String)> {
    let mut function = String::new();
    let mut section = String::new();
    let mut lines = vec![(String::new(), String::new())];
    for line in text.lines() {
        let trimmed = line.trim_start();
        let rust_fn = ["pub fn ", "fn ", "pub const fn ", "const fn "]
            .iter()
            .find_map(|p| trimmed.strip_prefix(p));
        let c_fn = (!line.starts_with([' ', '\t', '/', '#', '{', '}', '*'])
            && line.contains('(')
            && !line.trim_end().ends_with(';'))
        .then(|| {
            line.split('(')
                .next()
                .and_then(|head| head.split_whitespace().last())
        })
        .flatten();
        if let Some(name) = rust_fn
            .map(|r| r.split(['(', '<']).next().unwrap_or(r))
            .or(c_fn)
        {
            function = name.trim_start_matches('*').to_string();
            section.clear();
        } else if let Some(comment) = trimmed.strip_prefix("/*") {
            section = comment.trim_end().trim_end_matches("*/").trim().to_string();
        } else if let Some(comment) = trimmed.strip_prefix("//")
            && !comment.starts_with(['/', '!'])
        {
            section = comment.trim().to_string();
        }
        lines.push((function.clone(), section.clone()));
    }
    lines
}

/// The functions of a solve (`solve_with_iterations`/`<prefix>_solve_iterations`
/// and what it calls); instructions in the solver's other functions (the
/// firmware's `Params::zeroed`, the harness's parameter setters) run
/// outside the counted window.
const SOLVE_FUNCTIONS: [&str; 8] = [
    "solve_with_iterations",
    "solve_iterations",
    "check_params",
    "status",
    "last_status",
    "start",
    "iterate",
    "finish",
];

/// The phase of a line of `function` in `section`. The iteration's sections
/// are the description's: the stage terms of the Newton system (Phi_k,
/// the stage's pieces of Y and beta) are computed stage by stage inside
/// the factorisation (Schur: one section, "stage k+1: soft rows
/// eliminated, Phi = L D L', its pieces of Y and beta; then block k of Y's
/// L D L' and the forward solve"; Riccati: its backward recursion, whose
/// stage system is those terms), so those are one phase; Riccati's forward
/// pass is the step; the residual is the line search's, measured at the
/// trial point it moves to.
fn phase_of(function: &str, section: &str) -> &'static str {
    let is = |f: &str| function == f || function.ends_with(&format!("_{f}"));
    let starts = |prefixes: &[&str]| prefixes.iter().any(|p| section.starts_with(p));
    if is("iterate") {
        if starts(&[
            "soft rows eliminated",
            "stage k+1",
            "Riccati, backward",
            "Riccati, stage T",
        ]) {
            "Newton system and factorisation"
        } else if starts(&[
            "back substitution",
            "Newton step",
            "Riccati, forward",
            "stage T's ds, dt",
        ]) {
            "step"
        } else if starts(&[
            "line search",
            "residual at the trial step",
            "move to the trial point",
            "residual norms at the new point",
        ]) {
            "line search"
        } else {
            "iteration, other"
        }
    } else if is("start") {
        "start"
    } else if is("finish") {
        "finish"
    } else if SOLVE_FUNCTIONS.iter().any(|f| is(f)) {
        "check and call"
    } else {
        "outside the solve"
    }
}

/// The phases in the order of a solve, as printed and written.
const PHASES: [&str; 6] = [
    "check and call",
    "start",
    "Newton system and factorisation",
    "step",
    "line search",
    "finish",
];

/// The class of an instruction by its mnemonic: what the instructions of a
/// phase are spent on.
fn class_of(mnemonic: &str) -> &'static str {
    let m = mnemonic.split('.').next().unwrap_or(mnemonic);
    match m {
        "vldr" | "vldmia" | "vldmdb" | "vpop" => "FP load",
        "vstr" | "vstmia" | "vstmdb" | "vpush" => "FP store",
        "vadd" | "vsub" | "vmul" | "vnmul" | "vmla" | "vmls" | "vnmla" | "vnmls" | "vfma"
        | "vfms" | "vfnma" | "vfnms" | "vneg" | "vabs" | "vdiv" | "vsqrt" => "FP arithmetic",
        _ if m.starts_with('v') => "FP move, compare, convert",
        "ldr" | "ldrb" | "ldrh" | "ldrd" | "ldrsb" | "ldrsh" | "ldm" | "ldmia" | "ldmdb"
        | "pop" => "integer load",
        "str" | "strb" | "strh" | "strd" | "stm" | "stmia" | "stmdb" | "push" => "integer store",
        "b" | "bl" | "bx" | "blx" | "cbz" | "cbnz" | "tbb" | "tbh" | "beq" | "bne" | "bcs"
        | "bcc" | "bhs" | "blo" | "bmi" | "bpl" | "bvs" | "bvc" | "bhi" | "bls" | "bge" | "blt"
        | "bgt" | "ble" => "branch",
        _ if m.starts_with("it") => "branch",
        _ => "integer arithmetic (addresses, counters)",
    }
}

/// The instruction classes in the order printed.
const CLASSES: [&str; 8] = [
    "FP load",
    "FP store",
    "FP arithmetic",
    "FP move, compare, convert",
    "integer load",
    "integer store",
    "integer arithmetic (addresses, counters)",
    "branch",
];

/// Instructions executed per address by `firmware` counting the commands of
/// `file`, and the SysTick ticks of each solve: qemu's log of every
/// translation block it runs (`-d exec,nochain`) with one instruction per
/// block (`-singlestep`), read as it comes. The guest and its `-icount`
/// clock are the counting run's, so its ticks must be the counted ones.
fn trace(firmware: Firmware, name: &str, file: &str) -> (Vec<u64>, HashMap<u32, u64>) {
    let args = firmware.args(name, file, true);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let extra = ["-singlestep", "-d", "exec,nochain"];
    let (stdout, (pcs, unexpected), status) = qemu_run(firmware.elf(), &args, &extra, |stderr| {
        let mut pcs: HashMap<u32, u64> = HashMap::new();
        let mut unexpected = String::new();
        for line in BufReader::new(stderr).lines() {
            let line = line?;
            // `Trace 0: <host code> [<cs base>/<pc>/<flags>/<cflags>] <symbol>`
            let pc = line
                .strip_prefix("Trace ")
                .and_then(|rest| rest.split_once('['))
                .and_then(|(_, fields)| fields.split('/').nth(1))
                .and_then(|pc| u32::from_str_radix(pc, 16).ok());
            match pc {
                Some(pc) => *pcs.entry(pc).or_insert(0) += 1,
                // A chain left before a block runs (an interrupt or the
                // clock): the block is logged when it does run.
                None if line.starts_with("Stopped execution of TB chain") => {}
                // A block redone after it read the SysTick's registers
                // (-icount's I/O): only the clock reads around a solve.
                None if line.starts_with("cpu_io_recompile: rewound") => {}
                None if unexpected.len() < 4096 => {
                    unexpected.push_str(&line);
                    unexpected.push('\n');
                }
                None => {}
            }
        }
        Ok((pcs, unexpected))
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        status.success() && unexpected.is_empty(),
        "{name}: the traced run exited with {status}:\n{unexpected}"
    );
    let ticks = stdout
        .lines()
        .map(
            |line| match line.split_whitespace().collect::<Vec<_>>()[..] {
                ["C", ticks, _] => ticks.parse().expect("C ticks"),
                _ => panic!("{name}: unexpected line {line:?} of the traced run"),
            },
        )
        .collect();
    (ticks, pcs)
}

/// `(address, frames)` of each of `addresses` in `elf`'s line table
/// (`arm-none-eabi-addr2line -a -i`: the innermost frame first, then the
/// functions it is inlined into), each frame `(file, line)`.
fn line_table(elf: &Path, addresses: &[u32]) -> HashMap<u32, Vec<(String, usize)>> {
    let mut child = Command::new("arm-none-eabi-addr2line")
        .args(["-a", "-i", "-e"])
        .arg(elf)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run arm-none-eabi-addr2line");
    let mut stdin = child.stdin.take().expect("piped stdin");
    let input: String = addresses.iter().map(|a| format!("{a:#x}\n")).collect();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let output = child.wait_with_output().expect("addr2line's output");
    writer.join().expect("the writer").expect("write addresses");
    let mut table: HashMap<u32, Vec<(String, usize)>> = HashMap::new();
    let mut current = None;
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        if let Some(hex) = line.strip_prefix("0x") {
            current = u32::from_str_radix(hex, 16).ok();
            table.entry(current.expect("an address")).or_default();
        } else if let (Some(address), Some((file, rest))) = (current, line.rsplit_once(':')) {
            let number = rest.split_whitespace().next().and_then(|n| n.parse().ok());
            if let Some(number) = number {
                table
                    .get_mut(&address)
                    .expect("an address line first")
                    .push((file.to_string(), number));
            }
        }
    }
    table
}

/// Where a warm solve's instructions go, per phase and per section of the
/// description, with the classes of the instructions (loads, stores,
/// arithmetic...), printed and returned as the row's `phases`.
///
/// How: `firmware` is a build of the same code with a line table (the C
/// with `-g`, the Rust with `line-tables-only`; neither changes the code,
/// and every traced solve must take the counted build's instructions,
/// `count.warm`, to the tick). qemu counts the instructions run at each
/// address ([`trace`]) on the counting run's closed loop, once whole (a
/// cold solve and the warm ones) and once the cold solve alone: the
/// difference over the warm solves is per warm solve, the firmware's own
/// parsing and printing included. Each address is then the line of the
/// solver it was compiled from (the innermost frame in the solver's
/// source, addr2line), each line its function and section (the last
/// section comment before it, [`source_sections`]), each section its
/// phase ([`phase_of`]); the instructions that are no line of the solver's
/// (the firmware's parsing, library calls, the SysTick reads around the
/// solve) are left out, and the count's mean less the phases is printed as
/// "not the solver's lines" (memcpy, the clock reads, calls). With -O2
/// code moves between neighbouring lines, so a section's count is right to
/// the instructions scheduled across its border.
///
/// This leaves the solver's code and bits alone (another build only adds
/// a line table), and maps every instruction to the description's sections
/// rather than only to functions (the emitted C and Rust keep `start`,
/// `iterate` and `finish`, but the iteration is one function).
fn phase_study(
    firmware: Firmware,
    dir: &Path,
    name: &str,
    label: &str,
    count: &Count,
    source: Source,
) -> serde_json::Value {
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
    let tag = label.replace([',', ' '], "");
    let all = input_file(
        dir,
        &format!("{name}-{tag}-trace.txt"),
        &stdin_text(&problem, &steps),
    );
    let cold = input_file(
        dir,
        &format!("{name}-{tag}-trace-cold.txt"),
        &stdin_text(&problem, &steps[..1]),
    );
    let started = Instant::now();
    let (ticks, whole) = trace(firmware, name, &all);
    let (cold_ticks, first) = trace(firmware, name, &cold);
    let traced: Vec<u64> = ticks[1..]
        .iter()
        .map(|t| t * INSTRUCTIONS_PER_TICK)
        .collect();
    // One tick either way: single-stepping moves the clock's phase
    // against the solve's start (the SysTick reads are redone).
    assert!(
        traced.len() == count.warm.len()
            && traced
                .iter()
                .zip(&count.warm)
                .all(|(a, b)| a.abs_diff(*b) <= INSTRUCTIONS_PER_TICK),
        "{name} ({label}): the build with a line table runs other instructions than the \
         counted one: {traced:?} against {:?}",
        count.warm
    );
    assert!(
        cold_ticks.len() == 1 && cold_ticks[0].abs_diff(ticks[0]) <= 1,
        "{name} ({label}): the cold solve"
    );
    let solves = traced.len() as f64;
    let per_solve: HashMap<u32, f64> = whole
        .iter()
        .map(|(pc, n)| {
            let warm = n.saturating_sub(first.get(pc).copied().unwrap_or(0));
            (*pc, warm as f64 / solves)
        })
        .filter(|(_, n)| *n > 0.0)
        .collect();
    let mut addresses: Vec<u32> = per_solve.keys().copied().collect();
    addresses.sort_unstable();
    let table = line_table(firmware.elf(), &addresses);
    // The solver's source, named by the line table.
    let path = match &source {
        Source::C(path) => path.to_path_buf(),
        Source::Rust(_) => table
            .values()
            .flatten()
            .find(|(file, _)| source.matches(file))
            .map(|(file, _)| PathBuf::from(file))
            .unwrap_or_else(|| panic!("{name} ({label}): no line of the solver in the trace")),
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines = source_sections(&text);
    // The mnemonic of each traced address, from the same ELF.
    let (low, high) = (addresses[0], addresses[addresses.len() - 1]);
    let output = Command::new(OBJDUMP)
        .args(["-d", "--no-show-raw-insn"])
        .arg(format!("--start-address={low:#x}"))
        .arg(format!("--stop-address={:#x}", high + 4))
        .arg(firmware.elf())
        .output()
        .expect("run arm-none-eabi-objdump");
    let listing = String::from_utf8_lossy(&output.stdout);
    let mnemonics: HashMap<u32, &str> = instructions(&listing).collect();

    let mut phases: BTreeMap<&str, (f64, BTreeMap<&str, f64>)> = BTreeMap::new();
    let mut sections: BTreeMap<(String, String), f64> = BTreeMap::new();
    for (pc, n) in &per_solve {
        let frame = table
            .get(pc)
            .into_iter()
            .flatten()
            .find(|(file, _)| source.matches(file));
        let Some((_, line)) = frame else { continue };
        let (function, section) = &lines[(*line).min(lines.len() - 1)];
        let phase = phase_of(function, section);
        if phase == "outside the solve" {
            continue;
        }
        let class = class_of(mnemonics.get(pc).copied().unwrap_or("?"));
        let entry = phases.entry(phase).or_default();
        entry.0 += n;
        *entry.1.entry(class).or_default() += n;
        // A section's stages are one row: "...: stage 0", "...: stages 1..9".
        let section = section
            .rsplit_once(": stage")
            .map_or(section.as_str(), |(head, _)| head);
        *sections
            .entry((function.clone(), section.to_string()))
            .or_default() += n;
    }
    let attributed: f64 = phases.values().map(|(n, _)| n).sum();
    let rest = count.mean - attributed;

    println!(
        "\n{name} ({label}, f32) per warm solve ({solves} solves traced in {:.0?}): \
         {:.0} instructions counted",
        started.elapsed(),
        count.mean
    );
    let short = |c: &str| c.split(" (").next().unwrap_or(c).to_string();
    println!(
        "| phase | instructions | share | {} |",
        CLASSES.map(short).join(" | ")
    );
    println!("|---|---:|---:|{}", "---:|".repeat(CLASSES.len()));
    let mut rows = Vec::new();
    for phase in PHASES.iter().chain(["iteration, other"].iter()) {
        let Some((n, classes)) = phases.get(phase) else {
            continue;
        };
        let cells: Vec<String> = CLASSES
            .iter()
            .map(|c| format!("{:.0}", classes.get(c).copied().unwrap_or(0.0)))
            .collect();
        println!(
            "| {phase} | {n:.0} | {:.1}% | {} |",
            100.0 * n / count.mean,
            cells.join(" | ")
        );
        rows.push(serde_json::json!({
            "phase": phase,
            "instructions": n,
            "per_iteration": matches!(
                *phase,
                "Newton system and factorisation" | "step" | "line search" | "iteration, other"
            ).then(|| n / f64::from(iterations)),
            "classes": classes,
        }));
    }
    println!(
        "| not the solver's lines | {rest:.0} | {:.1}% |{}",
        100.0 * rest / count.mean,
        " |".repeat(CLASSES.len())
    );
    println!("| section (function: comment) | instructions per warm solve |");
    println!("|---|---:|");
    let mut by_size: Vec<(&(String, String), &f64)> = sections.iter().collect();
    by_size.sort_by(|a, b| b.1.total_cmp(a.1));
    let mut section_rows = Vec::new();
    for ((function, section), n) in by_size {
        if *n >= 0.005 * count.mean {
            println!("| {function}: {section} | {n:.0} |");
        }
        section_rows.push(serde_json::json!({
            "function": function,
            "section": section,
            "instructions": n,
        }));
    }
    serde_json::json!({
        "build": label,
        "traced_solves": traced.len(),
        "iterations": iterations,
        "counted_mean": count.mean,
        "not_solver_lines": rest,
        "phases": rows,
        "sections": section_rows,
    })
}

/// The object compiled with `-g` has the same code as the one without:
/// the same disassembly, relocations included.
fn same_code(plain: &Path, lines: &Path) {
    let code = |object: &Path| {
        let text = disassembly(object);
        let start = text.find("Disassembly of section").expect("a disassembly");
        text[start..].to_string()
    };
    assert!(
        code(plain) == code(lines),
        "{} and {}: -g changed the code",
        plain.display(),
        lines.display()
    );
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
