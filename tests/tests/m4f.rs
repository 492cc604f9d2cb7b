//! The emitted C on an emulated Cortex-M4F: bare metal under
//! `qemu-system-arm -M mps2-an386` (tests/m4f: vector table, FPU enable,
//! semihosting for the files and the output), built with
//! `arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard`.
//! It runs the C tests' harness (`tests/c/harness.c`) on a seeded session of
//! every shipped model and must answer what the host's build answers, bit for
//! bit; and it counts the instructions per solve of a closed loop with
//! `-icount shift=0` and the SysTick (calibrated on a loop of known length),
//! printed as the README's Cortex-M4F table.
//!
//! A missing tool is reported in one line and skips the test, except under
//! CI=true, where it fails (`.ci/run` installs them).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fastmpc_tests::c::*;
use fastmpc_tests::{MODELS, closed_loop, load_model};

const QEMU: &str = "qemu-system-arm";
const GCC: &str = "arm-none-eabi-gcc";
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
    require(GCC, what) && require(QEMU, what)
}

/// newlib's include folder. Debian's arm-none-eabi-gcc finds its own
/// freestanding <stdint.h> before newlib's, and then newlib's <inttypes.h>
/// has no PRIx64; putting newlib's folder first gives the hosted headers.
fn newlib_include() -> PathBuf {
    let out = Command::new(GCC)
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

/// The bare-metal ELF of `folder`'s solver with tests/m4f/main.c (the harness
/// plus counting), at `opt`, warning-free under the C tests' flags.
fn build_c_elf(folder: &Path, name: &str, opt: &str, elf: &Path) {
    let m4f = m4f_dir();
    let output = Command::new(GCC)
        .arg("-isystem")
        .arg(newlib_include())
        .args(STRICT)
        .args(CORTEX_M4F_TARGET)
        .arg(opt)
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
        .arg(folder.join(format!("{name}.c")))
        .arg("-lm")
        .arg("-o")
        .arg(elf)
        .output()
        .expect("run arm-none-eabi-gcc");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() && stderr.trim().is_empty(),
        "{GCC} {opt} on {name} ({}):\n{stderr}",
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
}

/// One of the two firmware programs: the C harness (tests/m4f/main.c, one
/// ELF per model) or the Rust one (tests/m4f/rust, every model in one ELF).
#[derive(Clone, Copy)]
enum Firmware<'a> {
    C(&'a Path),
    Rust(&'a Path),
}

impl Firmware<'_> {
    /// Run it on the commands in `file` (counting them when `count`).
    fn run(self, name: &str, file: &str, count: bool) -> Result<String, String> {
        let mode: &[&str] = if count { &["count"] } else { &[] };
        match self {
            Firmware::C(elf) => qemu(elf, &[&[file], mode].concat()),
            Firmware::Rust(elf) => qemu(elf, &[&[name, file], mode].concat()),
        }
    }
}

fn count_instructions(firmware: Firmware, dir: &Path, name: &str) -> Count {
    let problem = load_model(name);
    let iterations = problem.settings.iterations as u32;
    let steps: Vec<Step> = closed_loop(&problem, 0xc047 ^ name.len() as u64, COUNTED_STEPS + 1)
        .into_iter()
        .map(|params| Step::Solve {
            params,
            iterations,
            step_by_step: false,
        })
        .collect();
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
    }
}

/// The emitted f64 C on the emulated Cortex-M4F answers a seeded session of
/// every shipped model (resets, warm starts, step-by-step solves, 0 to 12
/// iterations, target states) as the host's gcc build does, bit for bit; and
/// its instructions per warm-started closed-loop solve are printed.
#[test]
fn c_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !tools() {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "m4f-c");
    println!(
        "| solver | instructions per solve (mean, max) | at 168 MHz, 1 instruction per cycle |"
    );
    println!("|---|---:|---:|");
    for name in MODELS {
        let problem = load_model(name);
        let folder = emit_model(name, &dir);
        let host = dir.join(format!("{name}-host"));
        compile_harness("gcc", &folder, name, &["-O2"], &host).unwrap_or_else(|e| panic!("{e}"));
        let elf = dir.join(format!("{name}.elf"));
        build_c_elf(&folder, name, "-O2", &elf);

        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let text = stdin_text(&problem, &steps);
        let expected = parse_answers(&run(&host, None, &text).unwrap_or_else(|e| panic!("{e}")));
        check_and_count(Firmware::C(&elf), &dir, name, &text, &expected);
    }
}

/// `firmware` answers the commands `text` as `expected` (the host's build)
/// does, bit for bit; then its instructions per solve are counted and
/// printed as a row of the README's table.
fn check_and_count(firmware: Firmware, dir: &Path, name: &str, text: &str, expected: &[Answer]) {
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
    println!(
        "| `{name}` | {:.0}, {} | {:.2} ms |",
        count.mean,
        count.max,
        count.mean / 168e3
    );
}

/// The target folder of this build (CARGO_TARGET_TMPDIR is its `tmp`).
fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR lies in the target folder")
        .to_path_buf()
}

const RUST_TARGET: &str = "thumbv7em-none-eabihf";

/// Whether rustc has the Cortex-M4F's standard library (rustup adds it;
/// `.ci/run` does). Says so when not, and fails under CI=true.
fn rust_target_installed() -> bool {
    let sysroot = Command::new("rustc")
        .args(["--print", "sysroot"])
        .output()
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
        .unwrap_or_default();
    let found = sysroot.join("lib/rustlib").join(RUST_TARGET).is_dir();
    if !found {
        let line =
            format!("the Rust target {RUST_TARGET} is not installed: skipping the Rust firmware");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{line} (CI=true: .ci/run adds it)");
        }
        println!("{line}");
    }
    found
}

/// `cargo build --release -p fastmpc-m4f --target thumbv7em-none-eabihf`:
/// the firmware with every shipped model's generated Rust module.
fn build_rust_firmware() -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = target_dir();
    let output = Command::new(cargo)
        .args([
            "build",
            "--release",
            "--quiet",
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
    target.join(RUST_TARGET).join("release/fastmpc-m4f")
}

/// The generated no_std Rust on the emulated Cortex-M4F answers a seeded
/// session of every shipped model as the generated Rust on the host does,
/// bit for bit; its instructions per warm-started closed-loop solve are
/// printed.
#[test]
fn rust_on_cortex_m4f_equals_the_host_and_is_counted() {
    if !(require(QEMU, "the Rust firmware under qemu") && rust_target_installed()) {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "m4f-rust");
    let elf = build_rust_firmware();
    let firmware = Firmware::Rust(&elf);
    println!(
        "| solver | instructions per solve (mean, max) | at 168 MHz, 1 instruction per cycle |"
    );
    println!("|---|---:|---:|");
    for name in MODELS {
        let problem = load_model(name);
        let steps = session(&problem, 0x4f ^ name.len() as u64, INSTANCES, false);
        let expected = rust_answers(&problem, &steps);
        check_and_count(
            firmware,
            &dir,
            name,
            &stdin_text(&problem, &steps),
            &expected,
        );
    }
}
