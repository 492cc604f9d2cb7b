//! The generator's budgets (issue 9, item 2), measured in one run:
//!
//! ```sh
//! cargo run --release -p fastmpc-codegen --features clarabel --example budgets
//! cargo run --release -p fastmpc-codegen --features clarabel --example budgets -- --masses 6,12 --no-rust
//! ```
//!
//! For the masses family (N masses in a chain, n = 2N states, m = N/2
//! inputs, T = 30, the boxes of `generated/models/masses.toml`) at
//! N = 6, 12, 24, and for the shipped axis model (T = 20), it prints one
//! row per solver: generate time (spec -> description -> C folder written),
//! `gcc -O2` compile time and peak memory of the solver's `.c`
//! (`/usr/bin/time -v`), its Cortex-M4F `-Os` `.text`, the release build
//! time of the generated Rust crate, flops and time per solve of the C
//! (`-O2 -ffp-contract=off`; the fastest of 5 batches, each a cold start:
//! `reset` then `solve`) and of the Rust crate (release, the same batches,
//! from an example written into the crate; not with `--no-rust`), and
//! Clarabel's solve-only time on the same QP (one solver set up once, then
//! solved again; Clarabel's defaults, presolve off, as in the bench)
//! measured in the same run, as a ratio to each.
//! `--kernels always,auto,never` puts the solver with every block on loop
//! kernels (`always`) and the unrolled one (`never`) of each model beside the
//! default one, which is how the kernel thresholds are measured
//! (`fastmpc-measure budgets` runs it at `--masses 4,6,8 --no-rust`).
//! Work files go to `target/budgets/`, the Rust crates to the system's
//! temporary folder (`fastmpc-budgets/`, outside this workspace).
//!
//! After the table it measures this core's peak (independent
//! multiply-adds, with and without FMA, on the vector features the build
//! has), against which the solves' GFlop/s are read.
//!
//! Besides the table it writes the rows and the options to
//! `target/measurements/budgets.json`, from which `fastmpc-measure budgets`
//! writes the tables of docs/measurements.md.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use fastmpc_codegen::describe::{Kernels, Options};
use fastmpc_codegen::emit::c;
use fastmpc_codegen::instance::clarabel_qp::ClarabelQp;
use fastmpc_codegen::instance::clarabel_qp::clarabel::solver::{DefaultSettingsBuilder, IPSolver};
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::instance::params_file::default_params;
use fastmpc_codegen::pipeline::{self, write_files};
use fastmpc_codegen::spec::problem::Factorization;

/// The Cortex-M4F flags of the size table (`tests/tests/suite/c_cross.rs`).
const CORTEX_M4F: [&str; 6] = [
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfpu=fpv4-sp-d16",
    "-mfloat-abi=hard",
    "-Os",
    "-ffp-contract=off",
];
/// Batches of timed solves; the fastest batch is reported (the machine is shared).
const BATCHES: usize = 5;
/// Wall time one batch aims at.
const BATCH_TIME: Duration = Duration::from_millis(300);

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

struct Args {
    masses: Vec<usize>,
    kernels: Vec<Kernels>,
    axis: bool,
    rust: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        masses: vec![6, 12, 24],
        kernels: vec![Kernels::Auto],
        axis: true,
        rust: true,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--masses" => {
                let v = it.next().ok_or("--masses needs a list, e.g. 6,12")?;
                args.masses = v
                    .split(',')
                    .map(|s| {
                        s.parse()
                            .map_err(|_| format!("--masses: {s} is not a count"))
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--kernels" => {
                let v = it.next().ok_or("--kernels needs a list, e.g. auto,never")?;
                args.kernels = v
                    .split(',')
                    .map(|s| match s {
                        "auto" => Ok(Kernels::Auto),
                        "always" => Ok(Kernels::Always),
                        "never" => Ok(Kernels::Never),
                        _ => Err(format!("--kernels: {s} is not auto, always or never")),
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--no-axis" => args.axis = false,
            "--no-rust" => args.rust = false,
            _ => {
                return Err(format!(
                    "unknown argument {a} (see the doc at the top of examples/budgets.rs)"
                ));
            }
        }
    }
    Ok(args)
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let work = root.join("target/budgets");
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    let mut specs: Vec<(String, String)> = args
        .masses
        .iter()
        .map(|&n| (format!("masses{n}"), masses_spec(n)))
        .collect();
    if args.axis {
        let path = root.join("generated/models/ardrone_axis.toml");
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        specs.push(("ardrone_axis".into(), text));
    }
    println!(
        "| model | n | m | kernels | factorisation | generate (s) | C (KB) | gcc -O2 (s) | gcc peak (MB) | M4F .text (KB) | Rust crate build (s) | flops/solve | C time/solve (us) | Clarabel solve-only (us) | C ratio | Rust time/solve (us) | Rust ratio |"
    );
    println!("|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    for (name, text) in &specs {
        for &kernels in &args.kernels {
            let row = measure(name, text, kernels, args.rust, &work)?;
            println!("{}", row.text());
            rows.push(row.json());
        }
    }
    let peak = peak_gflops(false);
    let peak_fused = cfg!(target_feature = "fma").then(|| peak_gflops(true));
    println!(
        "peak ({}, {PEAK_CHAINS} chains of {PEAK_LANES} doubles): multiply and add {peak:.1} GFlop/s, fused {}",
        vector_build().0,
        peak_fused.map_or("- (no FMA in this build)".into(), |p| format!(
            "{p:.1} GFlop/s"
        ))
    );
    let json = serde_json::json!({
        "peak": {
            "vector_features": vector_build().0,
            "rust_flags": rust_flags(),
            "chains": PEAK_CHAINS,
            "lanes": PEAK_LANES,
            "multiply_add_gflops": peak,
            "fused_gflops": peak_fused,
        },
        "options": {
            "masses": args.masses,
            "kernels": args.kernels.iter().map(|&k| kernels_name(k)).collect::<Vec<_>>(),
            "axis": args.axis,
            "rust": args.rust,
        },
        "batches": BATCHES,
        "batch_seconds": BATCH_TIME.as_secs_f64(),
        "host_compiler": "gcc -std=c99 -O2 -ffp-contract=off",
        "m4f_compiler": format!("arm-none-eabi-gcc -std=c99 {}", CORTEX_M4F.join(" ")),
        "rows": rows,
    });
    let dir = measurements_dir()?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let file = dir.join("budgets.json");
    std::fs::write(&file, format!("{json:#}\n")).map_err(|e| format!("{}: {e}", file.display()))?;
    eprintln!("budgets: wrote {}", file.display());
    Ok(())
}

/// `target/measurements/` of the target folder this example was built in
/// (`<target>/release/examples/budgets`), for `fastmpc-measure`.
fn measurements_dir() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("where this example is: {e}"))?;
    let target = exe
        .ancestors()
        .nth(3)
        .ok_or_else(|| format!("{} is not in a cargo target folder", exe.display()))?;
    Ok(target.join("measurements"))
}

/// One solver's measurements (times in seconds).
struct Row {
    name: String,
    nx: usize,
    nu: usize,
    horizon: usize,
    kernels: Kernels,
    factorization: Factorization,
    generate: f64,
    c_bytes: u64,
    gcc: f64,
    gcc_peak_mb: f64,
    m4f_text_bytes: usize,
    rust_build: Option<f64>,
    flops: usize,
    c_per_solve: f64,
    clarabel_per_solve: f64,
    rust_per_solve: Option<f64>,
}

impl Row {
    /// The row of the printed table.
    fn text(&self) -> String {
        let rust_s = self.rust_build.map_or("-".into(), |b| format!("{b:.1}"));
        let rust_cols = match self.rust_per_solve {
            Some(per) => format!("{:.1} | {:.1}", per * 1e6, self.clarabel_per_solve / per),
            None => "- | -".into(),
        };
        format!(
            "| {} | {} | {} | {} | {:?} | {:.2} | {:.0} | {:.1} | {:.0} | {:.0} | {rust_s} | {} | {:.1} | {:.1} | {:.1} | {rust_cols} |",
            self.name,
            self.nx,
            self.nu,
            kernels_name(self.kernels),
            self.factorization,
            self.generate,
            self.c_bytes as f64 / 1e3,
            self.gcc,
            self.gcc_peak_mb,
            self.m4f_text_bytes as f64 / 1e3,
            self.flops,
            self.c_per_solve * 1e6,
            self.clarabel_per_solve * 1e6,
            self.clarabel_per_solve / self.c_per_solve,
        )
    }

    /// The row for `budgets.json` (ratios are left to the reader).
    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "model": self.name,
            "nx": self.nx,
            "nu": self.nu,
            "horizon": self.horizon,
            "kernels": kernels_name(self.kernels),
            "factorization": self.factorization.name(),
            "generate_seconds": self.generate,
            "c_bytes": self.c_bytes,
            "gcc_o2_seconds": self.gcc,
            "gcc_o2_peak_mb": self.gcc_peak_mb,
            "m4f_text_bytes": self.m4f_text_bytes,
            "rust_build_seconds": self.rust_build,
            "flops_per_solve": self.flops,
            "c_micros_per_solve": self.c_per_solve * 1e6,
            "clarabel_micros_per_solve": self.clarabel_per_solve * 1e6,
            "rust_micros_per_solve": self.rust_per_solve.map(|s| s * 1e6),
        })
    }
}

/// The masses family at `n_masses` (n = 2 N, m = N / 2, T = 30).
fn masses_spec(n_masses: usize) -> String {
    let (nm, n, m) = (n_masses, 2 * n_masses, n_masses / 2);
    let mut a = vec![vec![0i32; n]; n];
    for i in 0..nm {
        a[i][nm + i] = 1;
        a[nm + i][i] = -2;
        if i > 0 {
            a[nm + i][i - 1] = 1;
        }
        if i + 1 < nm {
            a[nm + i][i + 1] = 1;
        }
    }
    let mut b = vec![vec![0i32; m]; n];
    for j in 0..m {
        b[nm + 2 * j][j] = 1;
        b[nm + 2 * j + 1][j] = -1;
    }
    let row = |r: &[i32]| {
        let items: Vec<String> = r.iter().map(|x| x.to_string()).collect();
        format!("[{}]", items.join(", "))
    };
    let rows = |m: &[Vec<i32>]| m.iter().map(|r| row(r)).collect::<Vec<_>>().join(", ");
    let names = |p: &str, k: usize| {
        let v: Vec<String> = (1..=k).map(|i| format!("\"{p}{i}\"")).collect();
        v.join(", ")
    };
    let states = format!("{}, {}", names("p", nm), names("v", nm));
    let mut c = vec![0i32; n];
    c[0] = 1;
    format!(
        "name = \"masses{nm}\"\nhorizon = 30\n\n[model]\nkind = \"continuous\"\ndt = 0.5\n\
         a = [{}]\nb = [{}]\nc = [{}]\nstates = [{states}]\ninputs = [{}]\n\n\
         [cost]\nq = {}\nr = {}\ntracking = false\n\n\
         [[boxes]]\non = [{states}]\nlower = -4.0\nupper = 4.0\n\n\
         [[boxes]]\non = [{}]\nlower = -0.5\nupper = 0.5\n\n\
         [solver]\niterations = 5\nkappa = 0.01\n",
        rows(&a),
        rows(&b),
        row(&c),
        names("u", m),
        row(&vec![1; n]),
        row(&vec![1; m]),
        names("u", m),
    )
}

fn kernels_name(k: Kernels) -> &'static str {
    match k {
        Kernels::Auto => "auto",
        Kernels::Always => "always",
        Kernels::Never => "never",
    }
}

fn measure(
    name: &str,
    text: &str,
    kernels: Kernels,
    rust: bool,
    work: &Path,
) -> Result<Row, String> {
    let options = Options {
        kernels,
        ..Options::default()
    };
    let dir = work.join(format!("{name}-{}", kernels_name(kernels)));
    let file = format!("{name}.toml");
    // generate: spec -> description -> C folder on disk
    let start = Instant::now();
    let accepted = pipeline::parse(text, &file, options).map_err(|e| e.to_string())?;
    accepted
        .write_c_folder(&c::Config::new(&file), &dir)
        .map_err(|e| e.to_string())?;
    let generate = start.elapsed().as_secs_f64();
    let source = dir.join(format!("{name}.c"));
    let c_bytes = std::fs::metadata(&source).map_err(|e| e.to_string())?.len();

    let object = dir.join(format!("{name}.o"));
    let (gcc_s, gcc_mb) = timed_compile(&source, &object)?;
    let m4f_text_bytes = m4f_text(&source, &dir.join(format!("{name}-m4f.o")))?;
    // Outside this workspace, or cargo takes it for a member.
    let crate_dir = std::env::temp_dir().join(format!(
        "fastmpc-budgets/{name}-{}-rust",
        kernels_name(kernels)
    ));
    let (rust_build, rust_per_solve) = if rust {
        let build = rust_crate_build(&accepted, &file, &crate_dir)?;
        let per = rust_time_per_solve(&accepted.problem, &crate_dir)?;
        (Some(build), Some(per))
    } else {
        (None, None)
    };
    let c_per_solve = c_time_per_solve(name, &dir, &object)?;
    let clarabel_per_solve = clarabel_solve_only(&accepted.problem)?;
    let p = &accepted.problem;
    Ok(Row {
        name: name.to_string(),
        nx: p.nx(),
        nu: p.nu(),
        horizon: p.horizon,
        kernels,
        factorization: p.settings.factorization,
        generate,
        c_bytes,
        gcc: gcc_s,
        gcc_peak_mb: gcc_mb,
        m4f_text_bytes,
        rust_build,
        flops: accepted.program.flops(accepted.program.layout.solve),
        c_per_solve,
        clarabel_per_solve,
        rust_per_solve,
    })
}

/// `gcc -O2 -c` under `/usr/bin/time -v`: (wall seconds, peak resident MB).
fn timed_compile(source: &Path, object: &Path) -> Result<(f64, f64), String> {
    let out = Command::new("/usr/bin/time")
        .args(["-v", "gcc", "-std=c99", "-O2", "-ffp-contract=off", "-c"])
        .arg(source)
        .arg("-o")
        .arg(object)
        .output()
        .map_err(|e| format!("/usr/bin/time gcc: {e}"))?;
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        return Err(format!("gcc -O2 {}: {err}", source.display()));
    }
    let field = |key: &str| {
        err.lines()
            .find_map(|l| l.trim().strip_prefix(key).map(|v| v.trim().to_string()))
            .ok_or_else(|| format!("/usr/bin/time -v printed no {key}"))
    };
    let wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss):")?;
    let seconds = wall
        .split(':')
        .try_fold(0.0, |acc, part| part.parse::<f64>().map(|v| acc * 60.0 + v))
        .map_err(|e| format!("elapsed {wall}: {e}"))?;
    let kb: f64 = field("Maximum resident set size (kbytes):")?
        .parse()
        .map_err(|e| format!("peak memory: {e}"))?;
    Ok((seconds, kb / 1e3))
}

/// `.text` of the solver built for the Cortex-M4F at `-Os`.
fn m4f_text(source: &Path, object: &Path) -> Result<usize, String> {
    let status = Command::new("arm-none-eabi-gcc")
        .args(["-std=c99"])
        .args(CORTEX_M4F)
        .arg("-c")
        .arg(source)
        .arg("-o")
        .arg(object)
        .status()
        .map_err(|e| format!("arm-none-eabi-gcc: {e}"))?;
    if !status.success() {
        return Err(format!("arm-none-eabi-gcc {}: {status}", source.display()));
    }
    let out = Command::new("arm-none-eabi-size")
        .arg("-A")
        .arg(object)
        .output()
        .map_err(|e| format!("arm-none-eabi-size: {e}"))?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| {
            let mut f = l.split_whitespace();
            (f.next() == Some(".text")).then(|| f.next()?.parse().ok())?
        })
        .ok_or_else(|| format!("no .text in {}", object.display()))
}

/// Release build time of the generated Rust crate (its own target folder,
/// offline: it depends on libm only).
fn rust_crate_build(accepted: &pipeline::Accepted, file: &str, dir: &Path) -> Result<f64, String> {
    let files = accepted.rust_crate(file).map_err(|e| e.to_string())?;
    write_files(&files, dir).map_err(|e| e.to_string())?;
    // Only the crate itself is timed: libm is built first.
    let cargo = |extra: &[&str]| {
        Command::new("cargo")
            .args(["build", "--release", "--offline", "--quiet"])
            .args(extra)
            .current_dir(dir)
            .env("CARGO_TARGET_DIR", dir.join("target"))
            .env("RUSTFLAGS", rust_flags())
            .status()
            .map_err(|e| format!("cargo build: {e}"))
    };
    let status = cargo(&["-p", "libm"])?;
    if !status.success() {
        return Err(format!(
            "cargo build -p libm in {}: {status}",
            dir.display()
        ));
    }
    let start = Instant::now();
    let status = cargo(&[])?;
    if !status.success() {
        return Err(format!("cargo build in {}: {status}", dir.display()));
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Seconds per cold solve of the generated Rust crate in `dir` (built by
/// [`rust_crate_build`]), timed as the C is: an example of the crate runs
/// `reset` + `solve` on the default parameters in batches and prints the
/// fastest batch's seconds per solve.
fn rust_time_per_solve(problem: &fastmpc_codegen::Problem, dir: &Path) -> Result<f64, String> {
    if !problem.polytopes.is_empty() {
        return Err("the Rust timing sets x0, w, target and bounds only: no polytopes".into());
    }
    let params = default_params(problem);
    let list = |v: &[f64]| {
        let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", items.join(", "))
    };
    let package = &problem.name;
    let example = format!(
        r#"use std::time::Instant;
use {package}::{{Params, Solver}};

fn main() {{
    let mut s = Box::new(Solver::new());
    let mut p = Params::zeroed();
    p.x0 = {x0};
    p.w = {w};
    p.target = {target};
    for (slot, v) in p.bounds_mut().into_iter().zip({bounds}) {{
        *slot = v;
    }}
    let (batches, target) = ({BATCHES}usize, {batch}f64);
    let mut reps = 1u64;
    // calibrate: double reps until a batch takes a tenth of the target
    loop {{
        let t0 = Instant::now();
        for _ in 0..reps {{
            s.reset();
            std::hint::black_box(s.solve(std::hint::black_box(&p)));
        }}
        if t0.elapsed().as_secs_f64() > 0.1 * target {{
            break;
        }}
        reps *= 2;
    }}
    reps *= 10;
    let mut best = f64::INFINITY;
    for _ in 0..batches {{
        let t0 = Instant::now();
        for _ in 0..reps {{
            s.reset();
            std::hint::black_box(s.solve(std::hint::black_box(&p)));
        }}
        best = best.min(t0.elapsed().as_secs_f64() / reps as f64);
    }}
    println!("{{best:.9e}}");
}}
"#,
        x0 = list(params.x0.as_slice()),
        w = list(params.w.as_slice()),
        target = list(params.target.as_slice()),
        bounds = list(&params.bounds),
        batch = BATCH_TIME.as_secs_f64(),
    );
    let examples = dir.join("examples");
    std::fs::create_dir_all(&examples).map_err(|e| format!("{}: {e}", examples.display()))?;
    std::fs::write(examples.join("budgets_time.rs"), example).map_err(|e| e.to_string())?;
    let out = Command::new("cargo")
        .args([
            "run",
            "--release",
            "--offline",
            "--quiet",
            "--example",
            "budgets_time",
        ])
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .env("RUSTFLAGS", rust_flags())
        .output()
        .map_err(|e| format!("cargo run: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "the Rust timing in {}: {}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    text.trim()
        .parse()
        .map_err(|e| format!("the Rust timing printed {text}: {e}"))
}

/// Seconds per cold solve of the compiled C (the fastest of [`BATCHES`]).
fn c_time_per_solve(name: &str, dir: &Path, object: &Path) -> Result<f64, String> {
    let driver = dir.join("budgets_main.c");
    std::fs::write(&driver, timing_driver(name)).map_err(|e| e.to_string())?;
    let exe: PathBuf = dir.join("budgets_main");
    let status = Command::new("gcc")
        .args([
            "-std=c99",
            "-O2",
            "-ffp-contract=off",
            "-D_POSIX_C_SOURCE=199309L",
        ])
        .arg("-I")
        .arg(dir)
        .arg(&driver)
        .arg(object)
        .arg("-lm")
        .arg("-o")
        .arg(&exe)
        .status()
        .map_err(|e| format!("gcc driver: {e}"))?;
    if !status.success() {
        return Err(format!("gcc {}: {status}", driver.display()));
    }
    let out = Command::new(&exe)
        .arg(BATCHES.to_string())
        .arg(BATCH_TIME.as_secs_f64().to_string())
        .output()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("{}: {}", exe.display(), text));
    }
    text.trim()
        .parse()
        .map_err(|e| format!("{} printed {text}: {e}", exe.display()))
}

/// A C program: `reset` + `solve` on the default parameters in batches of
/// about `argv[2]` seconds; prints the fastest batch's seconds per solve.
fn timing_driver(name: &str) -> String {
    format!(
        r#"#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"

static double now(void)
{{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}}

int main(int argc, char **argv)
{{
    static {name}_workspace ws;
    {name}_params p;
    int batches = argc > 1 ? atoi(argv[1]) : 5;
    double target = argc > 2 ? atof(argv[2]) : 0.3;
    double best = 1e30;
    long reps = 1;
    {name}_init(&ws);
    {name}_default_params(&p);
    /* calibrate: double reps until a batch takes a tenth of the target */
    for (;;) {{
        double t0 = now();
        for (long i = 0; i < reps; ++i) {{
            {name}_reset(&ws);
            (void){name}_solve(&ws, &p);
        }}
        if (now() - t0 > 0.1 * target) break;
        reps *= 2;
    }}
    reps *= 10;
    for (int b = 0; b < batches; ++b) {{
        double t0 = now();
        for (long i = 0; i < reps; ++i) {{
            {name}_reset(&ws);
            (void){name}_solve(&ws, &p);
        }}
        double per = (now() - t0) / (double)reps;
        if (per < best) best = per;
    }}
    printf("%.9e\n", best);
    return 0;
}}
"#
    )
}

/// Seconds per Clarabel solve of the same QP (set up once, solved again;
/// the fastest of [`BATCHES`]).
fn clarabel_solve_only(problem: &fastmpc_codegen::Problem) -> Result<f64, String> {
    let qp = ClarabelQp::new(&export_qp(problem, &default_params(problem)));
    let settings = || {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .build()
            .expect("valid Clarabel settings")
    };
    let mut solver = qp.setup(settings())?;
    let t0 = Instant::now();
    solver.solve();
    let once = t0.elapsed();
    let reps = ((BATCH_TIME.as_secs_f64() / once.as_secs_f64().max(1e-6)) as usize).max(1);
    let mut best = f64::INFINITY;
    for _ in 0..BATCHES {
        let t0 = Instant::now();
        for _ in 0..reps {
            solver
                .update_data(&qp.p.nzval, &qp.q, &qp.a.nzval, &qp.b)
                .map_err(|e| format!("Clarabel update: {e}"))?;
            solver.solve();
        }
        best = best.min(t0.elapsed().as_secs_f64() / reps as f64);
    }
    Ok(best)
}

/// Chains of independent multiply-adds the probe runs side by side: more
/// than the FP pipes' latency times their count, so none waits.
const PEAK_CHAINS: usize = 12;
/// Lanes of each chain: one AVX2 register of doubles (two SSE2 ones).
const PEAK_LANES: usize = 4;

/// This core's peak in GFlop/s (two flops per multiply-add), measured by
/// [`PEAK_CHAINS`] chains of [`PEAK_LANES`] doubles each updated by
/// `x = x * m + c` (a multiplication and an addition) or, when `fused`,
/// `x.mul_add(m, c)` (one instruction when the build has FMA; without it
/// `mul_add` is a library call, which is not a peak, so the caller asks
/// only then). The compiler vectorises the lanes with what the build
/// targets (AVX2 here, see .cargo/config.toml), so this is the peak the
/// kernels could reach in the same build. The fastest of [`BATCHES`].
fn peak_gflops(fused: bool) -> f64 {
    let steps: u64 = 20_000_000;
    let mut best = f64::INFINITY;
    for _ in 0..BATCHES {
        let (m, c) = (
            std::hint::black_box(0.999_999_999f64),
            std::hint::black_box(1e-9f64),
        );
        let mut v = std::hint::black_box([[1.0f64; PEAK_LANES]; PEAK_CHAINS]);
        let start = Instant::now();
        for _ in 0..steps {
            for chain in v.iter_mut() {
                for x in chain.iter_mut() {
                    *x = if fused { x.mul_add(m, c) } else { *x * m + c };
                }
            }
        }
        std::hint::black_box(&v);
        best = best.min(start.elapsed().as_secs_f64());
    }
    (2 * PEAK_CHAINS * PEAK_LANES) as f64 * steps as f64 / best / 1e9
}

/// The x86 vector extensions this example was compiled with, and the
/// RUSTFLAGS that give the generated crates it builds the same (the
/// workspace's .cargo/config.toml does not reach a crate outside the
/// workspace), so the kernels and the peak are measured on one instruction
/// set.
fn vector_build() -> (&'static str, &'static str) {
    if cfg!(all(target_feature = "avx2", target_feature = "fma")) {
        ("AVX2 and FMA", "-C target-feature=+avx2,+fma")
    } else if cfg!(target_feature = "avx2") {
        ("AVX2", "-C target-feature=+avx2")
    } else if cfg!(target_arch = "x86_64") {
        ("SSE2 (the x86-64 baseline)", "")
    } else {
        ("the target's baseline", "")
    }
}

/// The RUSTFLAGS of [`vector_build`].
fn rust_flags() -> &'static str {
    vector_build().1
}
