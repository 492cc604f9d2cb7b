//! The STM32F405 example (examples/stm32f405): the generated f32 Crazyflie
//! solver in a SysTick-driven 20 Hz loop, flying a simulated quadrotor.
//!
//! Built as a user builds it (`cargo build --release`, in its folder, for
//! thumbv7em-none-eabihf), it runs under the runner its
//! `.cargo/config.toml` names: `qemu-system-arm -M netduinoplus2` (an
//! STM32F405) with `-icount shift=0,sleep=off`. The test checks that
//! - the loop tracks its setpoints (within 1 cm at the end of each), every
//!   solve's status lets its input be applied, no period was missed, and
//!   each position the chip reports equals, bit for bit, that of the same
//!   flight (examples/stm32f405/src/flight.rs, included here) flown on the
//!   host with the same generated solver (fastmpc-generated's f32 module);
//! - every solve fits the 8 400 000 cycles of a period at 168 MHz, in
//!   instructions. Under `-icount shift=0` qemu's clock advances one
//!   nanosecond per instruction, and the SysTick, clocked at the emulated
//!   168 MHz, counts 0.168 per instruction: the firmware's calibration loop
//!   of 2 000 000 instructions reads 336 000 (checked), so a solve's
//!   instructions are its reported cycles / 0.168. On the Cortex-M4 each
//!   instruction takes at least one cycle, VDIV.F32 and VSQRT.F32 14: the
//!   instructions plus 13 per division and root (the interpreter counts
//!   them on the same solves) is the estimate of cycles printed, and
//!   checked against the period too. Flash wait states are not in it (the
//!   ART accelerator hides most at 5 wait states): README.md of the example
//!   says how to read the real chip's count.
//!
//! The board build (without the `emulator` feature: the PLL set-up, which
//! qemu cannot run as it models no RCC) is built too, and its ELF checked
//! for the STM32F405's memory map and the hard-float ABI.
//!
//! A missing qemu-system-arm or Rust target is said in one line and skips
//! the test, except under CI=true, where it fails (`.ci/run` installs them).
//! Both run with FASTMPC_FULL_TESTS=1 (as `.ci/run` does) and are skipped,
//! in one line, without it ([`fastmpc_tests::firmware_studies`]).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fastmpc_codegen::describe::interp::Machine;
use fastmpc_tests::c::{
    nested_cargo, private_copy, require, rust_target_installed, scratch, target_dir,
};

/// The example's solver, as the host builds it: the example's build.rs
/// generates the same module from the same spec.
mod mpc {
    pub use fastmpc_generated::f32::crazyflie::*;
}

/// The example's flight: plant, setpoints and controller, as on the chip.
#[path = "../../../examples/stm32f405/src/flight.rs"]
mod flight;

const RUST_TARGET: &str = "thumbv7em-none-eabihf";
/// The core clock of the example (its src/clock.rs) and its control rate.
const CORE_HZ: u64 = 168_000_000;
const RATE_HZ: u64 = 20;
/// The firmware's calibration loop (its src/timing.rs).
const CALIBRATION_INSTRUCTIONS: u64 = 2_000_000;
/// Extra cycles of one VDIV.F32 or VSQRT.F32 over the one counted (ARM
/// Cortex-M4 TRM, table 7-1: 14 cycles each).
const FPU_DIVIDE_EXTRA_CYCLES: u64 = 13;
/// How close to its setpoint the position must be at the end of each leg.
const TRACKING_TOLERANCE: f32 = 0.01;
/// The emulator's wall-clock limit: a firmware that waits forever would
/// otherwise hang the test.
const QEMU_TIMEOUT: Duration = Duration::from_secs(300);

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/stm32f405")
}

/// `cargo build --release [--features emulator]` in the example's folder,
/// as its README says; the ELF.
fn build_example(emulator: bool) -> PathBuf {
    let _cargo = nested_cargo();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = target_dir(env!("CARGO_TARGET_TMPDIR"));
    let mut command = Command::new(cargo);
    command.args(["build", "--release", "--quiet", "--locked"]);
    if emulator {
        command.args(["--features", "emulator"]);
    }
    let output = command
        .current_dir(example_dir())
        .env("CARGO_TARGET_DIR", &target)
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo");
    assert!(
        output.status.success(),
        "cargo build of examples/stm32f405 (emulator: {emulator}): {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let variant = if emulator { "emulator" } else { "board" };
    private_copy(
        &target.join(RUST_TARGET).join("release/fastmpc-stm32f405"),
        &scratch(env!("CARGO_TARGET_TMPDIR"), &format!("stm32f405-{variant}")),
        "fastmpc-stm32f405",
    )
}

/// The runner of the example's `.cargo/config.toml`, split into words.
fn runner() -> Vec<String> {
    let path = example_dir().join(".cargo/config.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let config: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    config["target"][RUST_TARGET]["runner"]
        .as_str()
        .unwrap_or_else(|| panic!("{path:?}: no runner for {RUST_TARGET}"))
        .split_whitespace()
        .map(String::from)
        .collect()
}

/// Run `elf` with the runner; its stdout, or a panic naming the exit
/// status and stderr.
fn run_under_qemu(elf: &Path) -> String {
    let words = runner();
    let mut child = Command::new(&words[0])
        .args(&words[1..])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", words[0]));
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
        if let Some(status) = child.try_wait().expect("wait for qemu") {
            break status;
        }
        if started.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{} under qemu: no exit after {QEMU_TIMEOUT:?}",
                elf.display()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = out.join().expect("stdout reader").expect("qemu's stdout");
    let stderr = err.join().expect("stderr reader").expect("qemu's stderr");
    assert!(
        status.success() && stderr.trim().is_empty(),
        "{} under qemu exited with {status}:\n{stderr}\n{stdout}",
        elf.display()
    );
    stdout
}

/// One period as the firmware reports it.
#[derive(Debug)]
struct Reported {
    code: u8,
    iterations: u32,
    solve_cycles: u64,
    position: [f32; 3],
}

/// The firmware's report: the calibration's cycles, the periods, the
/// overruns and the cycles per period it states.
struct Report {
    calibration: u64,
    period_cycles: u64,
    steps: Vec<Reported>,
    overruns: u64,
}

fn number<T: std::str::FromStr>(word: &str, line: &str) -> T {
    word.parse()
        .unwrap_or_else(|_| panic!("{word:?} in the report line {line:?} is not a number"))
}

fn parse_report(stdout: &str) -> Report {
    let mut calibration = None;
    let mut period_cycles = None;
    let mut overruns = None;
    let mut steps = Vec::new();
    for line in stdout.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["fastmpc", ..] => {
                let at = words.iter().position(|&w| w == "cycles").expect("cycles");
                period_cycles = Some(number(words[at - 1], line));
            }
            ["calibration:", n, "instructions", "in", cycles, "cycles"] => {
                assert_eq!(number::<u64>(n, line), CALIBRATION_INSTRUCTIONS, "{line}");
                calibration = Some(number(cycles, line));
            }
            ["columns:", ..] => {}
            ["step", k, code, iterations, cycles, x, y, z] => {
                assert_eq!(number::<usize>(k, line), steps.len(), "{line}");
                steps.push(Reported {
                    code: number(code, line),
                    iterations: number(iterations, line),
                    solve_cycles: number(cycles, line),
                    position: [number(x, line), number(y, line), number(z, line)],
                });
            }
            ["flight:", _, "steps,", n, "overruns,", ..] => overruns = Some(number(n, line)),
            _ => panic!("unexpected report line {line:?}"),
        }
    }
    Report {
        calibration: calibration.expect("a calibration line"),
        period_cycles: period_cycles.expect("a header line"),
        steps,
        overruns: overruns.expect("a flight line"),
    }
}

/// The flight on the host: per period the status code, the iterations,
/// the position after it, and the divisions plus square roots of its solve
/// (the interpreter running the solver's description in f32 on the same
/// parameters, warm-started as the chip's solver is).
fn host_flight() -> Vec<(u8, u32, [f32; 3], u64)> {
    let program =
        fastmpc_codegen::pipeline::load(fastmpc_tests::model_path("crazyflie"), Default::default())
            .unwrap_or_else(|e| panic!("{e}"))
            .program;
    let mut machine: Machine<f32> = Machine::zeroed(&program).expect("a valid description");
    let mut controller = flight::Controller::new();
    let mut plant = flight::Plant::new();
    let mut flown = Vec::new();
    for step in 0..flight::STEPS {
        let params = controller.prepare(&plant.state, &flight::setpoint(step));
        // The f32 parameters widened exactly; the interpreter rounds them
        // back to the same f32.
        let values: Vec<Vec<f64>> = [&params.x0[..], &params.w[..], &params.target[..]]
            .iter()
            .map(|field| field.iter().map(|&v| f64::from(v)).collect())
            .collect();
        let before = machine.executed;
        machine.run(&program, program.layout.solve, &values, mpc::ITERATIONS);
        let divisions_and_roots = (machine.executed.divisions - before.divisions)
            + (machine.executed.square_roots - before.square_roots);
        let (status, u) = controller.solve();
        plant.advance(&u);
        flown.push((
            status.code as u8,
            status.iterations,
            plant.position(),
            divisions_and_roots,
        ));
    }
    flown
}

#[test]
fn stm32f405_example_tracks_its_setpoints_and_every_solve_fits_the_period() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    if !(require("qemu-system-arm", "the STM32F405 example under qemu")
        && rust_target_installed(RUST_TARGET, "the STM32F405 example"))
    {
        return;
    }
    let elf = build_example(true);
    let report = parse_report(&run_under_qemu(&elf));

    // The emulated clock: 168 MHz of SysTick per 1e9 instructions a second.
    let expected = CALIBRATION_INSTRUCTIONS * CORE_HZ / 1_000_000_000;
    assert!(
        (expected..=expected + 4).contains(&report.calibration),
        "the calibration loop of {CALIBRATION_INSTRUCTIONS} instructions read {} cycles, \
         expected {expected} (168 MHz, one instruction per ns under -icount shift=0)",
        report.calibration
    );
    assert_eq!(report.period_cycles, CORE_HZ / RATE_HZ, "cycles per period");
    assert_eq!(report.overruns, 0, "periods missed");

    let host = host_flight();
    assert_eq!(report.steps.len(), host.len(), "periods flown");
    for (k, (chip, (code, iterations, position, _))) in report.steps.iter().zip(&host).enumerate() {
        assert!(
            chip.code <= 1,
            "step {k}: status code {} does not let its input be applied",
            chip.code
        );
        assert_eq!(
            (chip.code, chip.iterations),
            (*code, *iterations),
            "step {k}: the chip's status vs the host's"
        );
        let bits = |p: &[f32; 3]| p.map(f32::to_bits);
        assert_eq!(
            bits(&chip.position),
            bits(position),
            "step {k}: the chip's position {:?} vs the host's {position:?}",
            chip.position
        );
    }
    for end in [flight::STEPS / 2 - 1, flight::STEPS - 1] {
        let setpoint = flight::setpoint(end);
        let position = report.steps[end as usize].position;
        let error = (0..3)
            .map(|i| (position[i] - setpoint[i]).abs())
            .fold(0.0, f32::max);
        assert!(
            error < TRACKING_TOLERANCE,
            "step {end}: position {position:?}, setpoint {setpoint:?}: {error} m off"
        );
    }

    // Instructions per solve, and the estimate of cycles on the chip.
    let per_instruction = report.calibration as f64 / CALIBRATION_INSTRUCTIONS as f64;
    let instructions: Vec<f64> = report
        .steps
        .iter()
        .map(|s| s.solve_cycles as f64 / per_instruction)
        .collect();
    let estimates: Vec<f64> = instructions
        .iter()
        .zip(&host)
        .map(|(i, (.., divisions))| i + (FPU_DIVIDE_EXTRA_CYCLES * divisions) as f64)
        .collect();
    let period = report.period_cycles as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    for (k, (i, e)) in instructions.iter().zip(&estimates).enumerate() {
        assert!(
            *i < period && *e < period,
            "step {k}: {i:.0} instructions, about {e:.0} cycles: over the {period} cycles \
             of a period"
        );
    }
    println!(
        "| solver | periods | instructions per solve (mean, max) | cycles estimate (mean, max) \
         | of the period (max) | position error at the end of each leg |"
    );
    println!("|---|---:|---:|---:|---:|---|");
    println!(
        "| `crazyflie` f32 (T = {}, K = {}) | {} | {:.0}, {:.0} | {:.0}, {:.0} | {:.1} % | {} |",
        mpc::HORIZON,
        mpc::ITERATIONS,
        report.steps.len(),
        mean(&instructions),
        max(&instructions),
        mean(&estimates),
        max(&estimates),
        100.0 * max(&estimates) / period,
        [flight::STEPS / 2 - 1, flight::STEPS - 1]
            .map(|end| {
                let p = report.steps[end as usize].position;
                let s = flight::setpoint(end);
                let e = (0..3).map(|i| (p[i] - s[i]).abs()).fold(0.0, f32::max);
                format!("{e:.1e} m")
            })
            .join(", ")
    );
}

/// Reads a little-endian u16 or u32 of an ELF file.
fn le(bytes: &[u8], at: usize, width: usize) -> u64 {
    bytes[at..at + width]
        .iter()
        .rev()
        .fold(0, |acc, &b| acc << 8 | u64::from(b))
}

const FLASH: std::ops::Range<u64> = 0x0800_0000..0x0810_0000;
const RAM: std::ops::Range<u64> = 0x2000_0000..0x2002_0000;

/// The board's build (with the PLL set-up): an ARM ELF of the hard-float
/// ABI whose code and initial data load into the STM32F405's 1 MB of flash
/// and whose data and stack lie in its 128 KB of SRAM.
#[test]
fn stm32f405_board_build_fits_the_chips_memory_map() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    if !rust_target_installed(RUST_TARGET, "the STM32F405 example") {
        return;
    }
    let elf = build_example(false);
    let bytes = std::fs::read(&elf).unwrap_or_else(|e| panic!("{elf:?}: {e}"));
    assert_eq!(&bytes[..5], b"\x7fELF\x01", "a 32-bit ELF");
    assert_eq!(le(&bytes, 0x12, 2), 40, "e_machine: ARM");
    /// EF_ARM_ABI_FLOAT_HARD: floats passed in FPU registers.
    const HARD_FLOAT: u64 = 0x400;
    assert_ne!(le(&bytes, 0x24, 4) & HARD_FLOAT, 0, "the hard-float ABI");
    let entry = le(&bytes, 0x18, 4);
    assert!(FLASH.contains(&entry), "entry {entry:#x} in flash");
    let (offset, size, count) = (
        le(&bytes, 0x1c, 4) as usize,
        le(&bytes, 0x2a, 2) as usize,
        le(&bytes, 0x2c, 2) as usize,
    );
    let mut flash_used = 0;
    let mut ram_used = 0;
    for header in (0..count).map(|i| offset + i * size) {
        const LOAD: u64 = 1;
        let memory = le(&bytes, header + 0x14, 4);
        if le(&bytes, header, 4) != LOAD || memory == 0 {
            continue;
        }
        let (virtual_address, load_address) =
            (le(&bytes, header + 0x8, 4), le(&bytes, header + 0xc, 4));
        let file = le(&bytes, header + 0x10, 4);
        // What the file holds (code, .rodata, .data's initial values) is
        // flashed; .bss (memory only) is not.
        assert!(
            file == 0 || (FLASH.contains(&load_address) && load_address + file <= FLASH.end),
            "a segment loads at {load_address:#x}..+{file:#x}, outside the flash"
        );
        if FLASH.contains(&virtual_address) {
            flash_used += memory;
        } else {
            assert!(
                RAM.contains(&virtual_address) && virtual_address + memory <= RAM.end,
                "a segment lives at {virtual_address:#x}..+{memory:#x}, outside the SRAM"
            );
            flash_used += file;
            ram_used += memory;
        }
    }
    assert!(flash_used > 0, "something in flash");
    println!("STM32F405 board build: {flash_used} bytes of flash, {ram_used} of static RAM");
}
