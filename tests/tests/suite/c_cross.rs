//! The emitted C on other machines: cross-compiled (static) for 32-bit ARM,
//! AArch64 and 32-bit PowerPC (big-endian: catches layout assumptions) and
//! run under qemu-user on a fixed seeded set of instances of every shipped
//! model; equal to the host's build to 1e-12 relative. And compiled for a
//! Cortex-M4F without a warning, with each solver's .text and workspace size
//! printed (docs/measurements.md names the command).
//!
//! A missing cross compiler or emulator is reported in one line and skips
//! the test, except under CI=true, where it fails (`.ci/run` installs them).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};

use fastmpc_codegen::spec::problem::Precision;
use fastmpc_tests::c::*;
use fastmpc_tests::{CROSS_MODELS, load_model};

/// Where the scratch folders go.
const TMP: &str = env!("CARGO_TARGET_TMPDIR");

/// Instances per model under emulation (a few seconds each).
const INSTANCES: usize = 60;
/// Instances per model when the long studies are off (`FASTMPC_FULL_TESTS`).
const SHORT_INSTANCES: usize = 12;

/// The instances per model: all with FASTMPC_FULL_TESTS=1, else a few.
fn instances() -> usize {
    static FULL: OnceLock<bool> = OnceLock::new();
    let full = *FULL.get_or_init(|| {
        fastmpc_tests::full_tests(
            "c_cross",
            &format!(
                "{SHORT_INSTANCES} of {INSTANCES} instances per model, ARM and AArch64 skipped \
                 (PowerPC, 32-bit and big-endian, runs)"
            ),
        )
    });
    if full { INSTANCES } else { SHORT_INSTANCES }
}
/// The tolerance; with -ffp-contract=off and correctly rounded sqrt
/// the targets agree with the host bit for bit, which is printed.
const TOL: f64 = 1e-12;

/// The host's build of a model's harness, its stdin and its answers, made
/// once for the three targets.
struct Host {
    folder: PathBuf,
    binary: PathBuf,
    input: String,
    answers: Vec<Answer>,
}

fn host(name: &'static str) -> &'static Host {
    static HOSTS: OnceLock<Mutex<HashMap<&'static str, &'static Host>>> = OnceLock::new();
    let mut hosts = HOSTS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    hosts.entry(name).or_insert_with(|| {
        let problem = load_model(name);
        let dir = scratch(TMP, &format!("cross-host-{name}"));
        let folder = emit_model(name, &dir);
        let binary = dir.join("harness");
        compile_harness("gcc", &folder, name, &["-O2"], &binary).unwrap_or_else(|e| panic!("{e}"));
        let steps = session(&problem, 0xa11 ^ name.len() as u64, instances(), false);
        let input = stdin_text(&problem, &steps);
        let answers = parse_answers(&run(&binary, None, &input).unwrap_or_else(|e| panic!("{e}")));
        Box::leak(Box::new(Host {
            folder,
            binary,
            input,
            answers,
        }))
    })
}

/// `long`: a target left out when the long studies are off.
fn cross(compiler: &str, emulator: &str, long: bool) {
    let what = format!("the {compiler} build under {emulator}");
    if !require(compiler, &what) || !require(emulator, &what) {
        return;
    }
    if long && instances() < INSTANCES {
        return;
    }
    let dir = scratch(TMP, compiler);
    for name in CROSS_MODELS {
        let host = host(name);
        let target = dir.join(format!("{name}-{compiler}"));
        compile_harness(compiler, &host.folder, name, &["-O2", "-static"], &target)
            .unwrap_or_else(|e| panic!("{e}"));
        let expected = &host.answers;
        let got = parse_answers(
            &run(&target, Some(emulator), &host.input).unwrap_or_else(|e| panic!("{e}")),
        );
        assert_eq!(
            query(&target, Some(emulator), "N"),
            query(&host.binary, None, "N"),
            "{name} on {compiler}: params and workspace sizes"
        );
        let worst = assert_close(&format!("{name} on {compiler}"), &got, expected, TOL);
        println!(
            "{name} on {compiler} under {emulator}: {} answers, largest relative difference to the host {worst:.1e}",
            got.len()
        );
    }
}

#[test]
fn arm_linux_gnueabihf_under_qemu_arm_matches_the_host() {
    cross("arm-linux-gnueabihf-gcc", "qemu-arm", true);
}

#[test]
fn aarch64_linux_gnu_under_qemu_aarch64_matches_the_host() {
    cross("aarch64-linux-gnu-gcc", "qemu-aarch64", true);
}

#[test]
fn powerpc_linux_gnu_under_qemu_ppc_matches_the_host() {
    cross("powerpc-linux-gnu-gcc", "qemu-ppc", false);
}

/// Section sizes of an object file from `arm-none-eabi-size -A`.
fn section_size(object: &Path, section: &str) -> usize {
    let out = Command::new("arm-none-eabi-size")
        .arg("-A")
        .arg(object)
        .output()
        .expect("run arm-none-eabi-size");
    assert!(
        out.status.success(),
        "arm-none-eabi-size {}",
        object.display()
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let mut words = l.split_whitespace();
            if words.next() != Some(section) {
                return None;
            }
            words.next()?.parse::<usize>().ok()
        })
        .sum()
}

fn arm_none_eabi(args: &[&str], source: &Path, object: &Path) {
    let out = Command::new("arm-none-eabi-gcc")
        .args(STRICT)
        .args(CORTEX_M4F_TARGET)
        .arg("-Os")
        .args(args)
        .arg("-c")
        .arg(source)
        .arg("-o")
        .arg(object)
        .output()
        .expect("run arm-none-eabi-gcc");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stderr.trim().is_empty(),
        "arm-none-eabi-gcc on {}: {}\n{stderr}",
        source.display(),
        out.status
    );
}

/// Compiles for a Cortex-M4F (-Os, -Werror) in f64 and in f32 and prints
/// each solver's .text, .rodata and the workspace's size there (a static workspace in .bss), which must
/// be the generated Rust's WORKSPACE_BYTES.
#[test]
fn cortex_m4f_build_is_warning_free_and_sized() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    let what = "the Cortex-M4F build";
    if !require("arm-none-eabi-gcc", what) || !require("arm-none-eabi-size", what) {
        return;
    }
    let dir = scratch(TMP, "cortex-m4f");
    println!("| solver | precision | .text (bytes) | .rodata (bytes) | workspace (bytes) |");
    println!("|---|---|---:|---:|---:|");
    let mut rows = Vec::new();
    for name in CROSS_MODELS {
        for precision in [Precision::F64, Precision::F32] {
            let prefix = format!("{name}_{}", precision.name());
            let folder = emit_model_as(name, &dir, precision, &prefix);
            let object = dir.join(format!("{prefix}.o"));
            arm_none_eabi(&[], &folder.join(format!("{prefix}.c")), &object);
            let text = section_size(&object, ".text");
            let rodata = section_size(&object, ".rodata");
            assert!(text > 0, "{prefix}: no .text");

            let probe = dir.join(format!("{prefix}_probe.c"));
            std::fs::write(
                &probe,
                format!("#include \"{prefix}.h\"\n{prefix}_workspace {prefix}_probe_workspace;\n"),
            )
            .expect("write the probe");
            let probe_object = dir.join(format!("{prefix}_probe.o"));
            let include = format!("-I{}", folder.display());
            arm_none_eabi(&[&include], &probe, &probe_object);
            let workspace = section_size(&probe_object, ".bss");
            assert_eq!(
                workspace,
                rust_model_in(name, precision).workspace_bytes(),
                "{prefix}: the workspace on the Cortex-M4F vs the Rust WORKSPACE_BYTES"
            );
            println!(
                "| `{name}` | {} | {text} | {rodata} | {workspace} |",
                precision.name()
            );
            rows.push(serde_json::json!({
                "solver": name,
                "precision": precision.name(),
                "text_bytes": text,
                "rodata_bytes": rodata,
                "workspace_bytes": workspace,
            }));
        }
    }
    // For `fastmpc-measure m4f-sizes`: the table of docs/measurements.md.
    let out = fastmpc_tests::c::target_dir(TMP).join("measurements");
    std::fs::create_dir_all(&out).expect("create target/measurements");
    let json = serde_json::json!({
        "compiler": "arm-none-eabi-gcc -Os -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard",
        "rows": rows,
    });
    let file = out.join("m4f-sizes.json");
    std::fs::write(&file, serde_json::to_string_pretty(&json).expect("JSON"))
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}
