//! `fastmpc-measure`: refreshes the measurement tables of
//! `docs/measurements.md` and the README's headline. It runs the commands that measure (the
//! generator's `inspect`, `fastmpc fly --json`, `fastmpc-bench --json`),
//! renders their JSON as Markdown tables and writes each between its
//! markers (`<!-- generated: NAME ... -->` ... `<!-- end generated: NAME -->`)
//! with the date, the commit, the machine and the exact commands. Nothing in
//! those blocks is typed by hand, so re-running refreshes every number.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, ValueEnum};

mod markers;
mod provenance;
mod studies;
mod tables;

use provenance::Provenance;

#[derive(Debug, Parser)]
#[command(
    name = "fastmpc-measure",
    version,
    about = "Refresh the tables of docs/measurements.md"
)]
struct Args {
    /// What to measure (default: factorisations and flights, about a minute
    /// once built; the bench takes many minutes, `--quick` fewer).
    #[arg(value_enum)]
    sources: Vec<Source>,
    /// The files whose generated blocks are rewritten (each block is in one).
    #[arg(long, default_values = ["docs/measurements.md", "README.md"])]
    file: Vec<PathBuf>,
    /// Run the bench with `--quick` (fewer steps and rounds, callgrind on one
    /// row); `f32-small-kappa` on 100-step loops instead of 500.
    #[arg(long)]
    quick: bool,
    /// Build the bench with OSQP (`--features osqp`; needs cmake).
    #[arg(long)]
    osqp: bool,
    /// Random fields per sweep (calm air, seed 2026; disturbed, seed 2027).
    #[arg(long, default_value_t = 100)]
    fields: usize,
    /// Render the sweeps table from existing `sweep.json` files (written by
    /// `sweep --out` or `sweep merge --out`) instead of flying: the commands
    /// in the header are rebuilt from each file's campaign (seed, fields,
    /// density, disturbance, planners, convexifiers). With `m4f`: the
    /// `m4f-*.json` files a run of the Cortex-M4F test wrote (`.ci/run`'s,
    /// say) instead of running it.
    #[arg(long, num_args = 1.., value_name = "FILE", requires = "measured")]
    from_json: Vec<PathBuf>,
    /// With `--from-json`: when, at which commit and on what machine those
    /// runs were made, for the header (the files do not record it), e.g.
    /// "2026-12-21, commit 61f64e8, `AMD EPYC` (2 cores, shared)".
    #[arg(long, value_name = "TEXT")]
    measured: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Source {
    /// `inspect` of every shipped spec: flops and workspace of both factorisations.
    Factorisations,
    /// `fly --json` of the default scenario: both planners, f64 and f32.
    Flights,
    /// `sweep --json`: random fields, calm and disturbed, both convexifiers and planners.
    Sweeps,
    /// `fastmpc-bench --json`: the timing, Schur-against-Riccati and closed-loop tables.
    Bench,
    /// The Cortex-M4F test under qemu: instructions per solve, C and Rust, f64 and f32,
    /// and tinympc-rs beside our f32 Crazyflie solver (minutes).
    M4f,
    /// `runtime_cost --json`: the axis and Crazyflie solvers folded and with
    /// A and B at run time (per solve, per stage); callgrind counts when valgrind runs.
    RuntimeCost,
    /// The hard-row test's two families: feasibility by Clarabel, `ok` codes, the continuation.
    HardRows,
    /// The Cortex-M4F build of `c_cross`: `.text`, `.rodata` and workspace per solver, f64 and f32.
    M4fSizes,
    /// f32 against f64 on 500-step closed loops of every shipped model (minutes).
    F32Accuracy,
    /// The generator's budgets (`examples/budgets.rs`): the masses family and
    /// the axis model, then the kernel thresholds (minutes; gcc, arm-none-eabi-gcc, /usr/bin/time).
    Budgets,
    /// f32 against f64 and the optimum at small kappa (many minutes; `--quick` fewer).
    F32SmallKappa,
    /// The flops of one Newton iteration by section (`examples/describe_stats.rs`).
    FlopsBySection,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run(mut args: Args) -> Result<(), String> {
    // Every command runs from the workspace root, as the docs show it.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::set_current_dir(&root).map_err(|e| format!("{}: {e}", root.display()))?;
    if !args.from_json.is_empty() {
        args.sources = match args.sources[..] {
            [] | [Source::Sweeps] => vec![Source::Sweeps],
            [Source::M4f] => vec![Source::M4f],
            _ => {
                return Err(
                    "--from-json renders one table from files: give `sweeps` (or nothing) or `m4f`"
                        .into(),
                );
            }
        };
    }
    if args.sources.is_empty() {
        args.sources = vec![Source::Factorisations, Source::Flights];
    }
    for source in &args.sources {
        for (name, body) in measure(*source, &args)? {
            write_block(&args.file, name, &body)?;
        }
    }
    Ok(())
}

/// Writes block `name` into the one file of `files` that has its markers
/// (at once, so a long run keeps what it measured).
fn write_block(files: &[PathBuf], name: &str, body: &str) -> Result<(), String> {
    for file in files {
        let text = std::fs::read_to_string(file)
            .map_err(|e| format!("{}: cannot read: {e}", file.display()))?;
        if !text.contains(&markers::begin(name)) {
            continue;
        }
        let text =
            markers::replace(&text, name, body).map_err(|e| format!("{}: {e}", file.display()))?;
        std::fs::write(file, text).map_err(|e| format!("{}: cannot write: {e}", file.display()))?;
        eprintln!("fastmpc-measure: {name} written to {}", file.display());
        return Ok(());
    }
    Err(format!("no file of {files:?} has the block `{name}`"))
}

/// The blocks one source fills: `(block name, header and tables)`.
fn measure(source: Source, args: &Args) -> Result<Vec<(&'static str, String)>, String> {
    let mut p = Provenance::start();
    match source {
        Source::Factorisations => {
            let mut specs = Vec::new();
            for spec in shipped_specs()? {
                let v = p.run_json(&[
                    "cargo",
                    "run",
                    "--release",
                    "-q",
                    "-p",
                    "fastmpc-codegen",
                    "--",
                    "inspect",
                    &spec,
                ])?;
                specs.push((spec, v));
            }
            let table = tables::factorisations(&specs)?;
            Ok(vec![("factorisations", format!("{}\n{table}", p.header()))])
        }
        Source::Flights => {
            let mut runs = Vec::new();
            for precision in ["f64", "f32"] {
                for planner in ["none", "route"] {
                    let v = p.run_json(&[
                        "cargo",
                        "run",
                        "--release",
                        "-q",
                        "--",
                        "fly",
                        "--json",
                        "--no-plots",
                        "--planner",
                        planner,
                        "--precision",
                        precision,
                    ])?;
                    runs.push((precision, v));
                }
            }
            let table = tables::flights(&runs)?;
            Ok(vec![("flights", format!("{}\n{table}", p.header()))])
        }
        Source::M4f if !args.from_json.is_empty() => {
            let measured = args.measured.as_deref().unwrap_or_default();
            let runs = read_json_files(&args.from_json)?;
            Ok(vec![(
                "m4f",
                format!(
                    "Measured {measured}, by\n\n```sh\n{M4F_COMMAND}\n```\n\nRendered from its `m4f-*.json` by `fastmpc-measure m4f --from-json`.\n\n{}",
                    tables::m4f(&runs)?
                ),
            )])
        }
        Source::M4f => {
            let dir = studies::measurements_dir();
            let files: Vec<PathBuf> = [
                "c-f64",
                "rust-f64",
                "c-f32",
                "c-f32-fma",
                "rust-f32",
                "tinympc",
            ]
            .iter()
            .map(|build| dir.join(format!("m4f-{build}.json")))
            .collect();
            let runs = run_for_json(&mut p, M4F_COMMAND, &files)?;
            Ok(vec![(
                "m4f",
                format!("{}\n{}", p.header(), tables::m4f(&runs)?),
            )])
        }
        Source::RuntimeCost => {
            let v = p.run_json(&[
                "cargo",
                "run",
                "--release",
                "-q",
                "-p",
                "fastmpc-codegen",
                "--example",
                "runtime_cost",
                "--",
                "--json",
            ])?;
            Ok(vec![(
                "runtime-cost",
                format!("{}\n{}", p.header(), tables::runtime_cost(&v)?),
            )])
        }
        Source::HardRows => {
            let dir = studies::measurements_dir();
            let files: Vec<PathBuf> = HARD_ROW_SEEDS
                .iter()
                .map(|seed| dir.join(format!("hard-rows-{seed}.json")))
                .collect();
            let runs = run_for_json(&mut p, HARD_ROWS_COMMAND, &files)?;
            Ok(vec![(
                "hard-rows",
                format!("{}\n{}", p.header(), tables::hard_rows(&runs)?),
            )])
        }
        Source::M4fSizes => {
            let file = studies::measurements_dir().join("m4f-sizes.json");
            let v = run_for_json(&mut p, M4F_SIZES_COMMAND, &[file])?.remove(0);
            Ok(vec![(
                "m4f-sizes",
                format!("{}\n{}", p.header(), tables::m4f_sizes(&v)?),
            )])
        }
        Source::F32Accuracy => {
            let file = studies::measurements_dir().join("f32-accuracy.json");
            let v = run_for_json(&mut p, F32_ACCURACY_COMMAND, &[file])?.remove(0);
            Ok(vec![(
                "f32-accuracy",
                format!("{}\n{}", p.header(), tables::f32_accuracy(&v)?),
            )])
        }
        Source::Budgets => studies::measure_budgets(),
        Source::F32SmallKappa => studies::measure_f32_small_kappa(args.quick),
        Source::FlopsBySection => studies::measure_flops_by_section(),
        Source::Sweeps if !args.from_json.is_empty() => {
            let measured = args.measured.as_deref().unwrap_or_default();
            let table = sweeps_from_json(&args.from_json, measured)?;
            Ok(vec![("sweeps", table)])
        }
        Source::Sweeps => {
            let fields = args.fields.to_string();
            let mut runs = Vec::new();
            for (air, seed) in [("calm", "2026"), ("disturbed", "2027")] {
                let mut command = vec![
                    "cargo",
                    "run",
                    "--release",
                    "-q",
                    "--",
                    "sweep",
                    "--json",
                    "--fields",
                    &fields,
                    "--seed",
                    seed,
                ];
                if air == "disturbed" {
                    command.push("--disturb");
                }
                runs.push((air, p.run_json(&command)?));
            }
            let table = tables::sweeps(&runs)?;
            Ok(vec![("sweeps", format!("{}\n{table}", p.header()))])
        }
        Source::Bench => {
            let mut command = vec!["cargo", "run", "--release", "-q", "-p", "fastmpc-bench"];
            if args.osqp {
                command.extend(["--features", "osqp"]);
            }
            command.extend(["--", "--json"]);
            if args.quick {
                command.push("--quick");
            }
            let v = p.run_json(&command)?;
            let header = p.header();
            Ok(vec![
                (
                    "headline",
                    format!("{header}\n{}", tables::bench_headline(&v)?),
                ),
                (
                    "bench-timing",
                    format!("{header}\n{}", tables::bench_timing(&v)?),
                ),
                (
                    "bench-factorisations",
                    format!("{header}\n{}", tables::bench_factorisations(&v)?),
                ),
                (
                    "bench-closed-loop",
                    format!("{header}\n{}", tables::bench_closed_loop(&v)?),
                ),
            ])
        }
    }
}

/// The Cortex-M4F test's counted runs, one at a time (the counts do not
/// depend on the load, the emulator's wall time does). `CI=true` makes a
/// missing tool fail instead of skipping.
const M4F_COMMAND: &str = "FASTMPC_FULL_TESTS=1 CI=true cargo test --release -p fastmpc-tests --test suite -- --test-threads=1 is_counted";

/// The Cortex-M4F size test of `c_cross` (`CI=true`: a missing tool fails).
const M4F_SIZES_COMMAND: &str = "FASTMPC_FULL_TESTS=1 CI=true cargo test --release -p fastmpc-tests --test suite -- cortex_m4f_build_is_warning_free_and_sized";

/// The closed-loop study of `f32_accuracy`, in full (500 steps per model).
const F32_ACCURACY_COMMAND: &str = "FASTMPC_FULL_TESTS=1 cargo test --release -p fastmpc-tests --test suite -- f32_against_f64_on_the_closed_loop";

/// The hard-row test's two family tests (seeds [`HARD_ROW_SEEDS`]).
const HARD_ROWS_COMMAND: &str =
    "FASTMPC_FULL_TESTS=1 cargo test --release -p fastmpc-tests --test suite -- ok_only_when_true";
/// The seeds of `tests/tests/suite/hard_rows.rs`'s families, in the table's order.
const HARD_ROW_SEEDS: [u64; 2] = [17, 1717];

/// Runs `command` (leading `KEY=value` words are its environment) for the
/// JSON `files` it writes, removed first so that a file left by an earlier
/// run cannot pass for this one's; the files, parsed.
fn run_for_json(
    p: &mut Provenance,
    command: &str,
    files: &[PathBuf],
) -> Result<Vec<serde_json::Value>, String> {
    for file in files {
        let _ = std::fs::remove_file(file);
    }
    let words: Vec<&str> = command.split(' ').collect();
    let split = words.iter().take_while(|w| w.contains('=')).count();
    let envs: Vec<(&str, &str)> = words[..split]
        .iter()
        .filter_map(|w| w.split_once('='))
        .collect();
    p.run(&envs, &words[split..])?;
    read_json_files(files)
}

/// Each of `files` parsed as JSON, errors naming the file.
fn read_json_files(files: &[PathBuf]) -> Result<Vec<serde_json::Value>, String> {
    files
        .iter()
        .map(|file| {
            let text = std::fs::read_to_string(file)
                .map_err(|e| format!("{}: cannot read: {e}", file.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: not JSON: {e}", file.display()))
        })
        .collect()
}

/// The sweeps block from `sweep.json` files already written: a header saying
/// when they were measured (`measured`, from the caller), the sweep commands
/// rebuilt from each file, the files, and the table.
fn sweeps_from_json(files: &[PathBuf], measured: &str) -> Result<String, String> {
    let mut runs = Vec::new();
    let mut commands = String::new();
    for (file, v) in files.iter().zip(read_json_files(files)?) {
        let command = tables::sweep_command(&v).map_err(|e| format!("{}: {e}", file.display()))?;
        commands.push_str(&command);
        commands.push('\n');
        let air = if v.get("disturbed").and_then(serde_json::Value::as_bool) == Some(true) {
            "disturbed"
        } else {
            "calm"
        };
        runs.push((air, v));
    }
    let table = tables::sweeps(&runs)?;
    // The files' own directories name the runs (`dense_calm/sweep.json`);
    // where they were kept on the measuring machine is of no use to a reader.
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            let tail: Vec<_> = f.iter().rev().take(2).collect();
            let tail: PathBuf = tail.into_iter().rev().collect();
            format!("`{}`", tail.display())
        })
        .collect();
    Ok(format!(
        "Measured {measured}, by\n\n```sh\n{commands}```\n\nRendered from their `sweep.json` ({}) by `fastmpc-measure sweeps --from-json`.\n\n{table}",
        names.join(", ")
    ))
}

/// `generated/models/*.toml`, sorted.
fn shipped_specs() -> Result<Vec<String>, String> {
    let dir = Path::new("generated/models");
    let mut specs: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| path.extension().is_some_and(|x| x == "toml"))
        .map(|path| path.display().to_string())
        .collect();
    specs.sort();
    Ok(specs)
}
