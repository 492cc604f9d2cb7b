//! What the C tests (`c_equivalence`, `c_cross`) share: emit a shipped
//! model's C, compile it with `tests/c/harness.c`, drive the harness through
//! stdin and stdout, and compute the same answers with the generated Rust.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, OnceLock};

use crate::{model_path, random_params, seeded};
use fastmpc_codegen::describe::Options;
use fastmpc_codegen::describe::interp::{Float, Machine, param_values};
use fastmpc_codegen::emit::c;
use fastmpc_codegen::spec::problem::Precision;
use fastmpc_codegen::{Params, Problem, pipeline};
use nalgebra::DVector;
use rand::Rng;

/// The warning flags (with -Werror) and no FMA contraction.
pub const STRICT: [&str; 8] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wconversion",
    "-ffp-contract=off",
];

/// A Cortex-M4F with its single-precision FPU (hard-float calling convention).
pub const CORTEX_M4F_TARGET: [&str; 4] = [
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfpu=fpv4-sp-d16",
    "-mfloat-abi=hard",
];

/// The harness's model macros for a solver named `name` (harness.c's header).
pub fn harness_defines(name: &str) -> [String; 3] {
    [
        format!("-DMODEL={name}"),
        format!("-DMODEL_UPPER={}", name.to_ascii_uppercase()),
        format!("-DMODEL_HEADER=\"{name}.h\""),
    ]
}

/// A scratch folder `c-<tag>` under `tmp`, emptied. `tmp` is the test's
/// `env!("CARGO_TARGET_TMPDIR")` (cargo sets it for integration tests only,
/// so this library cannot name it itself).
pub fn scratch(tmp: &str, tag: &str) -> PathBuf {
    let _ = BUILD_CACHE.set(Path::new(tmp).join("c-harness-builds"));
    let dir = Path::new(tmp).join(format!("c-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create a scratch folder");
    dir
}

/// Emit the C folder of a shipped model into `dir/<name>/` as the CLI does.
pub fn emit_model(name: &str, dir: &Path) -> PathBuf {
    emit_model_as(name, dir, Precision::F64, name)
}

/// [`emit_model`] in `precision` with the C prefix `prefix` (also the
/// folder's name under `dir`): `generate --precision .. --prefix ..`.
pub fn emit_model_as(name: &str, dir: &Path, precision: Precision, prefix: &str) -> PathBuf {
    let folder = dir.join(prefix);
    let options = Options {
        precision: Some(precision),
        ..Options::default()
    };
    let config = c::Config::new(format!("{name}.toml")).with_prefix(prefix);
    pipeline::load(model_path(name), options)
        .and_then(|model| model.write_c_folder(&config, &folder))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    folder
}

/// [`emit_model`] with description `options` (e.g. every dense block on
/// loop kernels).
pub fn emit_model_with(
    name: &str,
    dir: &Path,
    options: fastmpc_codegen::describe::Options,
) -> PathBuf {
    let folder = dir.join(name);
    pipeline::load(model_path(name), options)
        .and_then(|model| model.write_c_folder(&c::Config::new(format!("{name}.toml")), &folder))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    folder
}

/// The harness's `-DREAL=` for a solver in `precision`.
pub fn harness_real(precision: Precision) -> &'static str {
    match precision {
        Precision::F64 => "-DREAL=double",
        Precision::F32 => "-DREAL=float",
    }
}

/// Where [`cached_compile`] keeps its builds: set by the first [`scratch`]
/// (whose `tmp` is the test's `CARGO_TARGET_TMPDIR`).
static BUILD_CACHE: OnceLock<PathBuf> = OnceLock::new();

/// Compile the harness with the solver of `folder` into `out` (through
/// [`cached_compile`]). Without `-DREAL=` the harness computes in
/// `double`; the define is then made explicit, so that the f64 builds of
/// every test are one build.
pub fn compile_harness(
    compiler: &str,
    folder: &Path,
    name: &str,
    flags: &[&str],
    out: &Path,
) -> Result<(), String> {
    let harness = Path::new(env!("CARGO_MANIFEST_DIR")).join("c/harness.c");
    let mut args: Vec<String> = STRICT.iter().map(|s| s.to_string()).collect();
    args.extend(flags.iter().map(|s| s.to_string()));
    if !flags.iter().any(|f| f.starts_with("-DREAL=")) {
        args.push(harness_real(Precision::F64).into());
    }
    args.extend(harness_defines(name));
    let sources = [harness, folder.join(format!("{name}.c"))];
    cached_compile(compiler, &args, folder, &sources, &["-lm"], out)
        .map_err(|stderr| format!("{compiler} {flags:?} on {name}: {stderr}"))
}

/// The Cortex-M4F object (`arm-none-eabi-gcc -O2 -c`, the C tests' flags,
/// in f32 also `-Wdouble-promotion -Wfloat-conversion`) of `folder`'s solver
/// `name`, as `out` (through [`cached_compile`]): the object `f32_solvers`
/// checks for soft-double calls and `m4f` links into its firmware.
pub fn cortex_m4f_object(
    folder: &Path,
    name: &str,
    precision: Precision,
    out: &Path,
) -> Result<(), String> {
    cortex_m4f_object_with(folder, name, precision, &[], out)
}

/// [`cortex_m4f_object`] with `extra` flags after the others (e.g. `-g`,
/// which m4f's per-phase study adds: gcc's code is the same with it).
pub fn cortex_m4f_object_with(
    folder: &Path,
    name: &str,
    precision: Precision,
    extra: &[&str],
    out: &Path,
) -> Result<(), String> {
    let mut args: Vec<String> = STRICT.iter().map(|s| s.to_string()).collect();
    if precision == Precision::F32 {
        args.extend(NO_DOUBLE.iter().map(|s| s.to_string()));
    }
    args.extend(CORTEX_M4F_TARGET.iter().map(|s| s.to_string()));
    args.extend(["-O2".to_string(), "-c".to_string()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    let sources = [folder.join(format!("{name}.c"))];
    cached_compile(ARM_GCC, &args, folder, &sources, &[], out).map_err(|stderr| {
        format!(
            "{ARM_GCC} -O2 -c on {name} ({}): {stderr}",
            precision.name()
        )
    })
}

/// The Cortex-M4F's bare-metal C compiler.
pub const ARM_GCC: &str = "arm-none-eabi-gcc";

/// What `float` code must also pass: no implicit promotion to double, no
/// implicit narrowing from it.
pub const NO_DOUBLE: [&str; 2] = ["-Wdouble-promotion", "-Wfloat-conversion"];

/// `compiler flags -I folder sources tail -o out`, failing (with the
/// exit status and the compiler's words) on an error or any warning.
///
/// Several test binaries compile the same sources with the same flags (the
/// host's -O2 harness of every shipped model is the reference of
/// `c_equivalence`, `c_cross`, `m4f` and `f32_solvers`; the f32 Cortex-M4F
/// object is checked by `f32_solvers` and run by `m4f`): a build is kept
/// under `target/tmp/c-harness-builds`, named by a hash of everything that
/// goes into it (the compiler and its `--version`, the flags, the contents
/// of the sources and of every file of `folder`, not their paths), and
/// copied from there when the same inputs come again. A build that failed
/// or warned is not kept.
pub fn cached_compile(
    compiler: &str,
    flags: &[String],
    folder: &Path,
    sources: &[PathBuf],
    tail: &[&str],
    out: &Path,
) -> Result<(), String> {
    let cached = BUILD_CACHE.get().map(|dir| {
        dir.join(format!(
            "{:016x}",
            build_key(compiler, flags, sources, tail, folder)
        ))
    });
    if let Some(cached) = &cached
        && std::fs::copy(cached, out).is_ok()
    {
        return Ok(());
    }
    let output = Command::new(compiler)
        .args(flags)
        .arg("-I")
        .arg(folder)
        .args(sources)
        .args(tail)
        .arg("-o")
        .arg(out)
        .output()
        .map_err(|e| format!("cannot run {compiler}: {e}"))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !stderr.trim().is_empty() {
        return Err(format!("{}:\n{stderr}", output.status));
    }
    if let Some(cached) = cached {
        keep_build(out, &cached);
    }
    Ok(())
}

/// The hash naming a build: the compiler and its version, the flags, the
/// contents of the sources and of every file in `folder` (sorted by name;
/// the paths themselves do not matter).
fn build_key(
    compiler: &str,
    flags: &[String],
    sources: &[PathBuf],
    tail: &[&str],
    folder: &Path,
) -> u64 {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    compiler.hash(&mut hasher);
    compiler_version(compiler).hash(&mut hasher);
    flags.hash(&mut hasher);
    tail.hash(&mut hasher);
    let mut files: Vec<PathBuf> = std::fs::read_dir(folder)
        .map(|entries| entries.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    for file in sources.iter().chain(files.iter().filter(|f| f.is_file())) {
        file.file_name().hash(&mut hasher);
        std::fs::read(file).unwrap_or_default().hash(&mut hasher);
    }
    hasher.finish()
}

/// `compiler --version`, asked once per compiler.
fn compiler_version(compiler: &str) -> String {
    static VERSIONS: OnceLock<Mutex<HashMap<String, String>>> = OnceLock::new();
    let mut versions = VERSIONS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    versions
        .entry(compiler.to_string())
        .or_insert_with(|| {
            Command::new(compiler)
                .arg("--version")
                .output()
                .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
                .unwrap_or_default()
        })
        .clone()
}

/// Keep the build `out` as `cached`: copied to a name of this copy's own
/// (process and count), then renamed, so a test reading the cache never sees half a file.
fn keep_build(out: &Path, cached: &Path) {
    let Some(dir) = cached.parent() else { return };
    static KEPT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = KEPT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let partial = cached.with_extension(format!("partial-{}-{n}", std::process::id()));
    let kept = std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::copy(out, &partial))
        .and_then(|_| std::fs::rename(&partial, cached));
    if kept.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
}

/// Run `binary` (under `runner`, e.g. qemu, when given) with `input` on
/// stdin; its stdout, or an error naming the exit status and stderr. Any
/// output on stderr (a sanitizer report) is an error too.
pub fn run(binary: &Path, runner: Option<&str>, input: &str) -> Result<String, String> {
    let mut command = match runner {
        Some(r) => {
            let mut c = Command::new(r);
            c.arg(binary);
            c
        }
        None => Command::new(binary),
    };
    let mut child = command
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", binary.display()))?;
    let mut stdin = child.stdin.take().expect("piped stdin");
    let text = input.to_string();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let output = child
        .wait_with_output()
        .map_err(|e| format!("{}: {e}", binary.display()))?;
    writer
        .join()
        .expect("the stdin writer")
        .map_err(|e| format!("writing to {}: {e}", binary.display()))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "{} exited with {}:\n{stderr}",
            binary.display(),
            output.status
        ));
    }
    Ok(String::from_utf8(output.stdout).expect("the harness prints ASCII"))
}

/// Whether `tool` runs. When it does not, say so in one line, and fail in CI
/// (`CI=true`) so a green CI means the run happened.
pub fn require(tool: &str, what: &str) -> bool {
    let found = Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        let line = format!("{tool} not found: skipping {what}");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{line} (CI=true: the tool must be installed, see .ci/run)");
        }
        println!("{line}");
    }
    found
}

/// The target folder of a test's build, from its `CARGO_TARGET_TMPDIR`
/// (the folder's `tmp`): where the firmware builds share the workspace's
/// host build dependencies.
pub fn target_dir(target_tmpdir: &str) -> PathBuf {
    Path::new(target_tmpdir)
        .parent()
        .expect("CARGO_TARGET_TMPDIR lies in the target folder")
        .to_path_buf()
}

/// Held by every test that runs a nested `cargo build` into the shared
/// target folder (the firmware builds) until it has copied what it reads
/// out of it: the tests share one process, and one test's build must not
/// rewrite an artifact another is reading.
pub fn nested_cargo() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A private copy of `artifact` under the test's scratch folder `dir`
/// (named `name`), taken while [`nested_cargo`] is held.
pub fn private_copy(artifact: &Path, dir: &Path, name: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let copy = dir.join(name);
    std::fs::copy(artifact, &copy)
        .unwrap_or_else(|e| panic!("copy {} to {}: {e}", artifact.display(), copy.display()));
    copy
}

/// Whether rustc has the standard library of `target` (rustup adds it;
/// `.ci/run` does). Says so when not (skipping `what`), and fails under
/// CI=true.
pub fn rust_target_installed(target: &str, what: &str) -> bool {
    let sysroot = Command::new("rustc")
        .args(["--print", "sysroot"])
        .output()
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
        .unwrap_or_default();
    let found = sysroot.join("lib/rustlib").join(target).is_dir();
    if !found {
        let line = format!("the Rust target {target} is not installed: skipping {what}");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{line} (CI=true: .ci/run adds it)");
        }
        println!("{line}");
    }
    found
}

// ---- the protocol -----------------------------------------------------------

/// One command for the harness (and the generated Rust).
#[derive(Debug, Clone)]
// A session is a few dozen steps: boxing the params would buy nothing.
#[allow(clippy::large_enum_variant)]
pub enum Step {
    Reset,
    /// `solve_iterations` (or start, iterate, finish when `step_by_step`).
    Solve {
        params: Params,
        iterations: u32,
        step_by_step: bool,
    },
    Target {
        setpoint: Vec<f64>,
        w: Vec<f64>,
    },
}

/// An answer: a solve's status and values, or a target state.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    Solve(Outcome),
    Target(Vec<f64>),
}

/// The status of a solve and everything the accessors return.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub iterations: u32,
    pub code: i32,
    pub capped: bool,
    pub finite: bool,
    /// Residuals (primal, dual, start), gap bound, first input, inputs,
    /// states, multipliers, terminal multipliers, slacks.
    pub values: Vec<f64>,
}

fn hex(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

fn unhex(word: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(word, 16).unwrap_or_else(|e| panic!("{word:?}: {e}")))
}

/// The harness's stdin for `steps`.
pub fn stdin_text(problem: &Problem, steps: &[Step]) -> String {
    let mut text = String::new();
    for step in steps {
        match step {
            Step::Reset => text.push_str("R\n"),
            Step::Solve {
                params,
                iterations,
                step_by_step,
            } => {
                text.push(if *step_by_step { 'I' } else { 'S' });
                text.push_str(&format!(" {iterations}"));
                for v in param_values(problem, params).iter().flatten() {
                    text.push(' ');
                    text.push_str(&hex(*v));
                }
                text.push('\n');
            }
            Step::Target { setpoint, w } => {
                text.push('T');
                for v in setpoint.iter().chain(w) {
                    text.push(' ');
                    text.push_str(&hex(*v));
                }
                text.push('\n');
            }
        }
    }
    text
}

/// The answers in the harness's stdout.
pub fn parse_answers(stdout: &str) -> Vec<Answer> {
    stdout
        .lines()
        .map(|line| {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("X") => {
                    let mut int = || -> i64 {
                        words
                            .next()
                            .and_then(|w| w.parse().ok())
                            .unwrap_or_else(|| panic!("bad result line {line:?}"))
                    };
                    let (iterations, code, capped, finite) = (int(), int(), int(), int());
                    Answer::Solve(Outcome {
                        iterations: iterations as u32,
                        code: code as i32,
                        capped: capped != 0,
                        finite: finite != 0,
                        values: words.map(unhex).collect(),
                    })
                }
                Some("T") => Answer::Target(words.map(unhex).collect()),
                _ => panic!("unexpected harness line {line:?}"),
            }
        })
        .collect()
}

/// Words of the one answer line to a query (`N`, `B`, `D`) after its letter.
pub fn query(binary: &Path, runner: Option<&str>, letter: &str) -> Vec<String> {
    let out = run(binary, runner, &format!("{letter}\n")).unwrap_or_else(|e| panic!("{e}"));
    let mut words = out.split_whitespace().map(str::to_string);
    assert_eq!(words.next().as_deref(), Some(letter), "answer to {letter}");
    words.collect()
}

/// `query` of `D` as numbers.
pub fn query_doubles(binary: &Path, runner: Option<&str>, letter: &str) -> Vec<f64> {
    query(binary, runner, letter)
        .iter()
        .map(|w| unhex(w))
        .collect()
}

/// A seeded session over `instances` random instances: a reset every tenth,
/// mostly `solve` with the spec's iterations, some step by step, some with
/// 0 or a few iterations, some over the cap (when `long`), and a target
/// state query every twentieth.
pub fn session(problem: &Problem, seed: u64, instances: usize, long: bool) -> Vec<Step> {
    let mut rng = seeded(seed);
    let default = problem.settings.iterations as u32;
    let mut steps = Vec::new();
    for i in 0..instances {
        if i % 10 == 0 {
            steps.push(Step::Reset);
        }
        let params = random_params(problem, &mut rng);
        let iterations = match i % 25 {
            7 => 0,
            11 => rng.random_range(1..=12),
            19 if long => 120,
            _ => default,
        };
        steps.push(Step::Solve {
            params,
            iterations,
            step_by_step: i % 5 == 3 && iterations <= 12,
        });
        if i % 20 == 5 {
            let out = &problem.model.c * DVector::from_fn(problem.nx(), |_, _| rng.random());
            steps.push(Step::Target {
                setpoint: out
                    .iter()
                    .map(|y| y + rng.random_range(-2.0..=2.0))
                    .collect(),
                w: (0..problem.nx())
                    .map(|_| 0.01 * rng.random_range(-1.0..=1.0))
                    .collect(),
            });
        }
    }
    steps
}

/// Where `c` and `rust` first differ in any bit (both NaN counting as equal).
pub fn bit_difference(c: &[Answer], rust: &[Answer]) -> Option<String> {
    if c.len() != rust.len() {
        return Some(format!("{} answers vs {}", c.len(), rust.len()));
    }
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    for (i, (a, b)) in c.iter().zip(rust).enumerate() {
        let (va, vb) = match (a, b) {
            (Answer::Solve(x), Answer::Solve(y)) => {
                let (sx, sy) = (
                    (x.iterations, x.code, x.capped, x.finite),
                    (y.iterations, y.code, y.capped, y.finite),
                );
                if sx != sy {
                    return Some(format!(
                        "answer {i}: (iterations, code, capped, finite) {sx:?} vs {sy:?}"
                    ));
                }
                (&x.values, &y.values)
            }
            (Answer::Target(x), Answer::Target(y)) => (x, y),
            _ => return Some(format!("answer {i}: {a:?} vs {b:?}")),
        };
        if va.len() != vb.len() {
            return Some(format!("answer {i}: {} values vs {}", va.len(), vb.len()));
        }
        if let Some(j) = (0..va.len()).find(|&j| !same(va[j], vb[j])) {
            return Some(format!(
                "answer {i}: value {j} differs: {:e} vs {:e}",
                va[j], vb[j]
            ));
        }
    }
    None
}

/// Bit for bit, C against Rust.
pub fn assert_same_bits(what: &str, c: &[Answer], rust: &[Answer]) {
    if let Some(difference) = bit_difference(c, rust) {
        panic!("{what}: C vs Rust: {difference}");
    }
}

/// Equal to `tol` relative to `max(1, max |reference|)` per answer; the
/// largest such difference found.
pub fn assert_close(what: &str, got: &[Answer], reference: &[Answer], tol: f64) -> f64 {
    assert_eq!(got.len(), reference.len(), "{what}: number of answers");
    let mut worst = 0.0f64;
    for (i, (a, b)) in got.iter().zip(reference).enumerate() {
        let (va, vb) = match (a, b) {
            (Answer::Solve(x), Answer::Solve(y)) => {
                assert_eq!(
                    (x.iterations, x.capped, x.finite),
                    (y.iterations, y.capped, y.finite),
                    "{what}: answer {i}: (iterations, capped, finite)"
                );
                (&x.values, &y.values)
            }
            (Answer::Target(x), Answer::Target(y)) => (x, y),
            _ => panic!("{what}: answer {i}: {a:?} vs {b:?}"),
        };
        assert_eq!(va.len(), vb.len(), "{what}: answer {i}: values");
        let scale = vb.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let err = va
            .iter()
            .zip(vb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale;
        assert!(
            err <= tol,
            "{what}: answer {i}: relative difference {err:.3e} > {tol:.0e}"
        );
        worst = worst.max(err);
    }
    worst
}

// ---- the generated Rust ---------------------------------------------------

/// The generated Rust solver of one model behind the protocol.
pub trait RustModel {
    fn answer(&mut self, problem: &Problem, step: &Step) -> Option<Answer>;
    fn bound_names(&self) -> Vec<String>;
    fn workspace_bytes(&self) -> usize;
}

/// The generated solvers' reals and the protocol's f64: rounded once on
/// the way in, widened exactly on the way out (the interpreter's trait).
pub use fastmpc_codegen::describe::interp::Float as Real;

/// Copy f64 `values` into a solver's reals.
fn fill<R: Real>(slots: &mut [R], values: &[f64]) {
    for (slot, v) in slots.iter_mut().zip(values) {
        *slot = R::from_f64(*v);
    }
}

/// A generated field as its reals in order: a vector, or one per stage.
pub trait Slots<R> {
    fn slots(&mut self) -> &mut [R];
}

macro_rules! slots {
    ($($real:ty),*) => {
        $(
            impl<const N: usize> Slots<$real> for [$real; N] {
                fn slots(&mut self) -> &mut [$real] {
                    self
                }
            }
            impl<const N: usize, const T: usize> Slots<$real> for [[$real; N]; T] {
                fn slots(&mut self) -> &mut [$real] {
                    self.as_flattened_mut()
                }
            }
        )*
    };
}
slots!(f32, f64);

macro_rules! rust_model {
    ($m:ident, $generated:path, $real:ty, |$g:ident, $problem:ident, $p:ident| $polytopes:block) => {
        mod $m {
            use super::{Answer, Outcome, Real, Slots, Step, fill};
            use fastmpc_codegen::{Params, Problem};
            use $generated as generated;

            /// The solver's reals.
            #[allow(dead_code)]
            type R = $real;

            pub struct Model(pub Box<generated::Solver>);

            fn widen(values: impl IntoIterator<Item = R>) -> impl Iterator<Item = f64> {
                values.into_iter().map(Real::to_f64)
            }

            fn params($problem: &Problem, $p: &Params) -> generated::Params {
                let mut $g = generated::Params::zeroed();
                fill(&mut $g.x0, $p.x0.as_slice());
                fill(&mut $g.w, $p.w.as_slice());
                // One target, or one per stage (`reference = "per_stage"`).
                fill(
                    Slots::slots(&mut $g.target),
                    &fastmpc_codegen::describe::interp::param_values($problem, $p)[2],
                );
                for (slot, field) in $g.bounds_mut().into_iter().enumerate() {
                    *field = R::from_f64($p.bounds[slot]);
                }
                $polytopes
                $g
            }

            impl super::RustModel for Model {
                fn answer(&mut self, problem: &Problem, step: &Step) -> Option<Answer> {
                    let s = &mut self.0;
                    match step {
                        Step::Reset => {
                            s.reset();
                            None
                        }
                        Step::Solve {
                            params: p,
                            iterations,
                            step_by_step,
                        } => {
                            let g = params(problem, p);
                            let status = if *step_by_step {
                                s.start(&g);
                                for _ in 0..*iterations {
                                    s.iterate(&g);
                                }
                                s.finish(&g);
                                s.status()
                            } else {
                                s.solve_with_iterations(&g, *iterations as usize)
                            };
                            let mut values: Vec<f64> = widen([
                                status.primal_residual,
                                status.dual_residual,
                                status.start_residual,
                                status.gap_bound,
                            ])
                            .collect();
                            values.extend(widen(s.first_input()));
                            values.extend(widen(s.inputs().into_iter().flatten()));
                            values.extend(widen(s.states().into_iter().flatten()));
                            values.extend(widen(s.multipliers().into_iter().flatten()));
                            values.extend(widen(s.terminal_multipliers()));
                            values.extend(widen(s.slacks().into_iter().flatten()));
                            let code = status.code as i32;
                            Some(Answer::Solve(Outcome {
                                iterations: status.iterations,
                                code,
                                capped: status.line_search_capped,
                                finite: status.finite,
                                values,
                            }))
                        }
                        Step::Target { setpoint, w } => {
                            let mut rs = [R::from_f64(0.0); generated::NY];
                            let mut ws = [R::from_f64(0.0); generated::NX];
                            fill(&mut rs, setpoint);
                            fill(&mut ws, w);
                            let xs = generated::target_state(&rs, &ws);
                            Some(Answer::Target(widen(xs).collect()))
                        }
                    }
                }

                fn bound_names(&self) -> Vec<String> {
                    generated::BOUND_NAMES.iter().map(|s| s.to_string()).collect()
                }

                fn workspace_bytes(&self) -> usize {
                    generated::WORKSPACE_BYTES
                }
            }
        }
    };
}

/// Every shipped model's generated Rust in f64 (`$f64`) and in f32 (`$f32`,
/// the generated crate's `f32` module).
macro_rules! rust_models {
    ($($name:ident: $f64:ident, $f32:ident, |$g:ident, $problem:ident, $p:ident| $polytopes:block)*) => {
        $(
            rust_model!($f64, fastmpc_generated::$name, f64, |$g, $problem, $p| $polytopes);
            rust_model!($f32, fastmpc_generated::f32::$name, f32, |$g, $problem, $p| $polytopes);
        )*

        /// The generated Rust of a shipped model in `precision` (a fresh,
        /// boxed workspace).
        pub fn rust_model_in(name: &str, precision: Precision) -> Box<dyn RustModel> {
            match (name, precision) {
                $(
                    (stringify!($name), Precision::F64) => Box::new($f64::Model(Box::new(
                        fastmpc_generated::$name::Solver::new(),
                    ))),
                    (stringify!($name), Precision::F32) => Box::new($f32::Model(Box::new(
                        fastmpc_generated::f32::$name::Solver::new(),
                    ))),
                )*
                _ => panic!("no generated Rust for {name}"),
            }
        }
    };
}

rust_models! {
    ardrone_axis: ardrone_axis, ardrone_axis_f32, |g, problem, p| {
        let _ = (problem, &mut g);
    }
    masses: masses, masses_f32, |g, problem, p| {
        let _ = (problem, &mut g);
    }
    crazyflie: crazyflie, crazyflie_f32, |g, problem, p| {
        let _ = (problem, &mut g);
    }
    crazyflie_t20: crazyflie_t20, crazyflie_t20_f32, |g, problem, p| {
        let _ = (problem, &mut g);
    }
    axis_track: axis_track, axis_track_f32, |g, problem, p| {
        // x0, w, target, lower_p, upper_p, then the run-time q and r.
        let v = fastmpc_codegen::describe::interp::param_values(problem, p);
        fill(&mut g.q, &v[5]);
        fill(&mut g.r, &v[6]);
    }
    crazyflie_ltv: crazyflie_ltv, crazyflie_ltv_f32, |g, problem, p| {
        // x0, w, target, then A(k) and B(k) per stage.
        let v = fastmpc_codegen::describe::interp::param_values(problem, p);
        fill(g.a.as_flattened_mut().as_flattened_mut(), &v[3]);
        fill(g.b.as_flattened_mut().as_flattened_mut(), &v[4]);
    }
    ardrone_planar: ardrone_planar, ardrone_planar_f32, |g, problem, p| {
        let group = &problem.polytopes[0];
        for (k, stage) in p.polytopes[0].iter().enumerate() {
            for r in 0..group.rows {
                for c in 0..group.states.len() {
                    g.polytope0_a[k][r][c] = R::from_f64(stage.a[(r, c)]);
                }
                g.polytope0_b[k][r] = R::from_f64(stage.b[r]);
            }
        }
    }
}
// The planar model with every dense block on loop kernels (tests/build.rs).
rust_model!(
    ardrone_planar_kernels,
    crate::kernel_models::ardrone_planar_kernels,
    f64,
    |g, problem, p| {
        let group = &problem.polytopes[0];
        for (k, stage) in p.polytopes[0].iter().enumerate() {
            for r in 0..group.rows {
                for c in 0..group.states.len() {
                    g.polytope0_a[k][r][c] = R::from_f64(stage.a[(r, c)]);
                }
                g.polytope0_b[k][r] = R::from_f64(stage.b[r]);
            }
        }
    }
);

/// The generated Rust of a shipped model in f64 (a fresh, boxed workspace).
pub fn rust_model(name: &str) -> Box<dyn RustModel> {
    match name {
        "ardrone_planar_kernels" => Box::new(ardrone_planar_kernels::Model(Box::default())),
        _ => rust_model_in(name, Precision::F64),
    }
}

/// The generated Rust's answers to `steps`.
pub fn rust_answers(problem: &Problem, steps: &[Step]) -> Vec<Answer> {
    rust_answers_in(problem, steps, Precision::F64)
}

/// The generated Rust's answers to `steps` in `precision`.
pub fn rust_answers_in(problem: &Problem, steps: &[Step], precision: Precision) -> Vec<Answer> {
    let mut model = rust_model_in(&problem.name, precision);
    steps
        .iter()
        .filter_map(|s| model.answer(problem, s))
        .collect()
}

// ---- the interpreter --------------------------------------------------------

/// The solver description's answers to `steps`, run by the interpreter in
/// precision `F` (every operation rounded to `F`, every constant and
/// parameter rounded once): what the generated solver in `F` must answer.
pub fn interpreted_answers<F: Float>(problem: &Problem, steps: &[Step]) -> Vec<Answer> {
    // The description for F's precision, as the generated solver in that
    // precision is described (the status's rounding floor is the precision's).
    let precision = if std::mem::size_of::<F>() == 4 {
        Precision::F32
    } else {
        Precision::F64
    };
    let options = Options {
        precision: Some(precision),
        ..Options::default()
    };
    let program = pipeline::load(model_path(&problem.name), options)
        .unwrap_or_else(|e| panic!("{}: {e}", problem.name))
        .program;
    interpreted_answers_of::<F>(&program, problem, steps)
}

/// [`interpreted_answers`] for any description `program` of `problem` (a
/// spec that is not shipped).
pub fn interpreted_answers_of<F: Float>(
    program: &fastmpc_codegen::describe::Program,
    problem: &Problem,
    steps: &[Step],
) -> Vec<Answer> {
    let program = program.clone();
    let l = &program.layout;
    let mut m: Machine<F> = Machine::zeroed(&program).expect("a valid description");
    let mut answers = Vec::new();
    for step in steps {
        match step {
            Step::Reset => m = Machine::zeroed(&program).expect("a valid description"),
            Step::Solve {
                params,
                iterations,
                step_by_step,
            } => {
                let values = param_values(problem, params);
                let k = *iterations as usize;
                if *step_by_step {
                    m.run(&program, l.start, &values, k);
                    for _ in 0..k {
                        m.run(&program, l.iterate, &values, k);
                    }
                    m.run(&program, l.finish, &values, k);
                } else {
                    m.run(&program, l.solve, &values, k);
                }
                let scalar = |id: fastmpc_codegen::describe::ir::ScalarId| m.scalars[id.0].to_f64();
                let stages = |id: fastmpc_codegen::describe::ir::ArrayId,
                              range: std::ops::Range<usize>| {
                    m.arrays[id.0][range]
                        .iter()
                        .flatten()
                        .map(|v| v.to_f64())
                        .collect::<Vec<f64>>()
                };
                let t = program.horizon;
                let mut values = vec![
                    scalar(l.status_primal),
                    scalar(l.status_dual),
                    scalar(l.status_start),
                    F::from_f64(program.gap_bound).to_f64(),
                ];
                values.extend(stages(l.du, 0..1));
                values.extend(stages(l.du, 0..t));
                values.extend(stages(l.x, 1..t + 1));
                values.extend(stages(l.nu, 0..t));
                if let Some(id) = l.nu_terminal {
                    values.extend(stages(id, 0..1));
                }
                if let Some(id) = l.slack {
                    values.extend(stages(id, 0..t + 1));
                }
                answers.push(Answer::Solve(Outcome {
                    iterations: scalar(l.status_iterations) as u32,
                    code: scalar(l.status_code) as i32,
                    capped: scalar(l.status_capped) > 0.5,
                    finite: scalar(l.status_finite) > 0.5,
                    values,
                }));
            }
            Step::Target { setpoint, w } => {
                // The emitted target_state: acc += M[i][j] * w[j], then the setpoint.
                let matrix = &program
                    .consts
                    .iter()
                    .find(|c| c.name == "TARGET_MATRIX")
                    .expect("a target matrix")
                    .rows;
                let nx = program.nx;
                let xs = (0..nx)
                    .map(|i| {
                        let mut acc = F::ZERO;
                        for (j, v) in w.iter().chain(setpoint).enumerate() {
                            acc = acc + F::from_f64(matrix[i][j]) * F::from_f64(*v);
                        }
                        acc.to_f64()
                    })
                    .collect();
                answers.push(Answer::Target(xs));
            }
        }
    }
    answers
}
