//! `fastmpc-codegen`: inspect a problem spec, solve one instance with the
//! reference solver, or export its flat QP. Output is JSON on stdout; every
//! error is one line on stderr and a non-zero exit.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::{Value, json};

use fastmpc_codegen::describe::cost;
use fastmpc_codegen::describe::ir::Counts;
use fastmpc_codegen::describe::{Kernels, Options, describe_with, riccati_on_kernels};
use fastmpc_codegen::emit::c;
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::instance::params_file::{bound_name, default_params, load_params};
use fastmpc_codegen::reference::{ReferenceSolver, Status, converge};
use fastmpc_codegen::spec::model::rows_of;
use fastmpc_codegen::spec::problem::{Factorization, Precision, StatusCode};
use fastmpc_codegen::{Params, Problem, pipeline};

#[derive(Debug, Parser)]
#[command(
    name = "fastmpc-codegen",
    version,
    about = "Specialised Fast MPC solvers from a TOML problem spec"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the problem a spec describes (sizes, rows, discrete model) as JSON.
    Inspect {
        /// The problem spec (TOML).
        spec: PathBuf,
        /// The kernels setting whose layout `dense_kernels` reports (as
        /// `generate --kernels`); the factorisation does not depend on it.
        #[arg(long, value_enum, default_value = "auto")]
        kernels: KernelsArg,
    },
    /// Solve one instance with the reference solver and print the result as JSON.
    Solve {
        /// The problem spec (TOML).
        spec: PathBuf,
        /// Run-time parameters (JSON); omitted fields take the documented defaults.
        #[arg(long, value_name = "FILE.json")]
        params: Option<PathBuf>,
        /// Newton iterations (default: the spec's).
        #[arg(long, value_name = "K", value_parser = parse_iterations)]
        iterations: Option<usize>,
        /// Barrier weight (default: the spec's).
        #[arg(long, value_name = "K", value_parser = parse_kappa)]
        kappa: Option<f64>,
        /// Solve to convergence instead (the continuation of the golden
        /// tests: kappa from 1 lowered tenfold per round down to --kappa,
        /// default 1e-8, each round to a residual of 1e-9 or the round-off
        /// floor); `converged` says whether every round got there and the
        /// status is `ok`.
        #[arg(long, conflicts_with = "iterations")]
        converge: bool,
    },
    /// Print the flat QP (1/2 x'Px + q'x, l <= Ax <= u, CSC) of one instance as JSON.
    ExportQp {
        /// The problem spec (TOML).
        spec: PathBuf,
        /// Run-time parameters (JSON); omitted fields take the documented defaults.
        #[arg(long, value_name = "FILE.json")]
        params: Option<PathBuf>,
    },
    /// Write the generated solver as a folder: C (header, source, build files,
    /// example) or a standalone Rust crate.
    Generate {
        /// The problem spec (TOML).
        spec: PathBuf,
        /// The language of the solver.
        #[arg(long, value_enum)]
        lang: Lang,
        /// The folder to write (created if missing; files in it are replaced).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Prefix of the C symbols and files, or the Rust crate's module
        /// (default: the spec's name). An f64 and an f32 build of one spec in
        /// one C program need two prefixes.
        #[arg(long, value_name = "NAME")]
        prefix: Option<String>,
        /// The solver's floating-point type, overriding `solver.precision`.
        #[arg(long, value_enum)]
        precision: Option<PrecisionArg>,
        /// Fused multiply-adds (`fma`/`fmaf`, one rounding), overriding
        /// `solver.fma`: `--fma true` or `--fma false`.
        #[arg(long)]
        fma: Option<bool>,
        /// Unroll the horizon too: straight-line code for every stage.
        #[arg(long)]
        unroll_horizon: bool,
        /// Where dense blocks run as loop kernels: `auto` (dense blocks of
        /// at least MIN_KERNEL_WORK multiplications, the Riccati recursion
        /// from MIN_RICCATI_KERNEL_WORK), `always`, `never`.
        #[arg(long, value_enum, default_value = "auto")]
        kernels: KernelsArg,
    },
}

/// `--kernels` of `generate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum KernelsArg {
    Auto,
    Always,
    Never,
}

impl From<KernelsArg> for Kernels {
    fn from(k: KernelsArg) -> Kernels {
        match k {
            KernelsArg::Auto => Kernels::Auto,
            KernelsArg::Always => Kernels::Always,
            KernelsArg::Never => Kernels::Never,
        }
    }
}

/// Languages of `generate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Lang {
    C,
    Rust,
}

/// Precisions of `generate --precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PrecisionArg {
    F64,
    F32,
}

impl PrecisionArg {
    fn precision(self) -> Precision {
        match self {
            PrecisionArg::F64 => Precision::F64,
            PrecisionArg::F32 => Precision::F32,
        }
    }
}

fn parse_iterations(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(k) if (1..=10_000).contains(&k) => Ok(k),
        _ => Err(format!(
            "expected a whole number from 1 to 10000, found {s:?}"
        )),
    }
}

fn parse_kappa(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(k) if k.is_finite() && k > 0.0 => Ok(k),
        _ => Err(format!("expected a positive, finite number, found {s:?}")),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    print!("{e}");
                    return ExitCode::SUCCESS;
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    eprintln!(
                        "fastmpc-codegen: expected a command: inspect, solve, export-qp or generate (see `fastmpc-codegen --help`)"
                    );
                    return ExitCode::from(2);
                }
                _ => {}
            }
            // clap's first paragraph, on one line, without the usage block.
            let text = e.render().to_string();
            let first: Vec<&str> = text
                .lines()
                .map(str::trim)
                .skip_while(|l| l.is_empty())
                .take_while(|l| !l.is_empty())
                .collect();
            let first = first.join(" ");
            let first = first.strip_prefix("error: ").unwrap_or(&first);
            eprintln!("fastmpc-codegen: {first} (see `fastmpc-codegen --help`)");
            return ExitCode::from(2);
        }
    };
    match run(&cli.command) {
        Ok(value) => {
            let mut out = std::io::stdout().lock();
            match serde_json::to_writer_pretty(&mut out, &value)
                .map_err(std::io::Error::from)
                .and_then(|()| writeln!(out))
            {
                Ok(()) => ExitCode::SUCCESS,
                // A reader that stopped early (`| head`) is not an error of ours.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(e) => fail(&format!("cannot write the output: {e}")),
            }
        }
        Err(message) => fail(&message),
    }
}

fn fail(message: &str) -> ExitCode {
    eprintln!("fastmpc-codegen: {}", message.replace('\n', " "));
    ExitCode::FAILURE
}

fn run(command: &Command) -> Result<Value, String> {
    match command {
        Command::Inspect { spec, kernels } => {
            let kernels = (*kernels).into();
            let options = Options {
                kernels,
                ..Options::default()
            };
            pipeline::load(spec, options)
                .map(|accepted| inspect(&accepted.problem, kernels))
                .map_err(|e| e.to_string())
        }
        Command::Solve {
            spec,
            params,
            iterations,
            kappa,
            converge,
        } => {
            let problem = load(spec)?;
            let params = read_params(&problem, params.as_deref())?;
            if *converge {
                Ok(solve_converged(
                    &problem,
                    &params,
                    kappa.unwrap_or(CONVERGE_KAPPA),
                ))
            } else {
                Ok(solve(&problem, &params, *iterations, *kappa))
            }
        }
        Command::ExportQp { spec, params } => {
            let problem = load(spec)?;
            let params = read_params(&problem, params.as_deref())?;
            serde_json::to_value(export_qp(&problem, &params)).map_err(|e| e.to_string())
        }
        Command::Generate {
            spec,
            lang,
            out,
            prefix,
            precision,
            fma,
            unroll_horizon,
            kernels,
        } => generate(
            spec,
            *lang,
            out,
            prefix.as_deref(),
            Options {
                unroll_horizon: *unroll_horizon,
                precision: precision.map(PrecisionArg::precision),
                fma: *fma,
                kernels: (*kernels).into(),
            },
        ),
    }
}

/// Write the solver folder; prints the files written.
fn generate(
    spec: &Path,
    lang: Lang,
    out: &Path,
    prefix: Option<&str>,
    options: Options,
) -> Result<Value, String> {
    let mut accepted = pipeline::load(spec, options).map_err(|e| e.to_string())?;
    // The file name only, so the output does not depend on where it ran.
    let source = spec.file_name().map_or_else(
        || spec.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let files = match lang {
        Lang::C => {
            let mut config = c::Config::new(source);
            if let Some(prefix) = prefix {
                config = config.with_prefix(prefix);
            }
            accepted.c_folder(&config)
        }
        Lang::Rust => {
            if let Some(prefix) = prefix {
                accepted.rename(prefix).map_err(|e| e.to_string())?;
            }
            accepted.rust_crate(&source)
        }
    }
    .map_err(|e| e.to_string())?;
    let written = pipeline::write_files(&files, out).map_err(|e| e.to_string())?;
    Ok(json!({
        "name": accepted.problem.name,
        "files": written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    }))
}

/// The problem of an accepted spec ([`pipeline::load`] decides for every command).
fn load(spec: &Path) -> Result<Problem, String> {
    pipeline::load(spec, Options::default())
        .map(|accepted| accepted.problem)
        .map_err(|e| e.to_string())
}

fn read_params(problem: &Problem, file: Option<&Path>) -> Result<Params, String> {
    match file {
        Some(path) => load_params(problem, path).map_err(|e| e.to_string()),
        None => Ok(default_params(problem)),
    }
}

/// Both factorisations of the Newton step for `problem`: flops of one
/// iteration, or why the factorisation does not apply, and whether it runs
/// on dense loop kernels; `settings.factorization` is the one the generated
/// solver uses (auto resolved: Riccati where it runs on kernels, else the
/// one the host cost model predicts faster, `describe::cost`).
fn factorizations(problem: &Problem, kernels: Kernels) -> Value {
    let options = Options {
        kernels,
        ..Options::default()
    };
    let one = |f: Factorization| match describe_with(problem, options, f) {
        Ok(program) => json!({
            "flops_per_iteration": program.flops(program.layout.iterate),
            "counts_per_iteration": counts_json(program.counts(program.layout.iterate)),
            "counts_per_solve": counts_json(program.counts(program.layout.solve)),
            "predicted_solve": {
                "host_ns": cost::HOST.predict(&program, program.layout.solve),
                "cortex_m4f_instructions": cost::CORTEX_M4F.predict(&program, program.layout.solve),
            },
            "flops_start": program.flops(program.layout.start),
            "flops_finish": program.flops(program.layout.finish),
            "workspace_bytes": program.workspace_bytes(),
            "dense_kernels": f == Factorization::Riccati
                && riccati_on_kernels(problem, kernels),
        }),
        Err(e) => json!({ "refused": e.to_string() }),
    };
    json!({
        "schur": one(Factorization::Schur),
        "riccati": one(Factorization::Riccati),
    })
}

/// What one Newton iteration executes, by kind (the cost model's inputs).
fn counts_json(c: Counts) -> Value {
    json!({
        "flops": c.flops,
        "fused": c.fused,
        "kernel_flops": c.kernel_flops,
        "divisions": c.divisions,
        "square_roots": c.square_roots,
        "loads": c.loads,
        "stores": c.stores,
    })
}

fn inspect(problem: &Problem, kernels: Kernels) -> Value {
    let stage_rows: Vec<Value> = (0..=problem.horizon)
        .map(|k| {
            let rows = problem.stage_rows(k);
            let soft = rows.iter().filter(|r| r.soft.is_some()).count();
            json!({ "stage": k, "hard": rows.len() - soft, "soft": soft })
        })
        .collect();
    let (hard, soft) = problem.row_counts();
    let s = &problem.settings;
    json!({
        "name": problem.name,
        "nx": problem.nx(),
        "nu": problem.nu(),
        "ny": problem.ny(),
        "horizon": problem.horizon,
        "states": problem.state_names,
        "inputs": problem.input_names,
        "axes": problem.axes,
        "input_rate": problem.input_rate,
        "tracking": problem.tracking,
        "stage_rows": stage_rows,
        "rows": { "hard": hard, "soft": soft },
        "barrier_terms": problem.barrier_terms(),
        "terminal_rows": problem.terminal.len(),
        "terminal": problem.terminal.iter().map(|t| json!({
            "state": problem.state_names[t.state],
            "value": t.value,
        })).collect::<Vec<_>>(),
        "bounds": (0..problem.bound_slots.len()).map(|i| bound_name(problem, i)).collect::<Vec<_>>(),
        "polytopes": problem.polytopes.iter().map(|g| json!({
            "states": g.states.iter().map(|&i| &problem.state_names[i]).collect::<Vec<_>>(),
            "rows": g.rows,
            "soft": g.soft.is_some(),
        })).collect::<Vec<_>>(),
        "settings": {
            "iterations": s.iterations,
            "kappa": s.kappa,
            "alpha": s.alpha,
            "beta": s.beta,
            "max_backtracks": s.max_backtracks,
            "warm_start": s.warm_start,
            "factorization": s.factorization.name(),
            "primal_tolerance": s.primal_tolerance,
        },
        "factorizations": factorizations(problem, kernels),
        "a": rows_of(&problem.model.a),
        "b": rows_of(&problem.model.b),
        "c": rows_of(&problem.model.c),
    })
}

/// One word for the outcome of a solve: its status code in lower case, the
/// generated solvers' `StatusCode` (`ok`, `primal_residual`, `residual_grew`,
/// `stalled`, `not_finite`, `invalid_params`, `hard_row_broken`).
fn outcome(status: &Status) -> String {
    status.code.c_name().to_ascii_lowercase()
}

/// The final kappa of `solve --converge` without `--kappa`: the barrier
/// solution is then within kappa * p of the QP's optimum (1e-8 per row).
const CONVERGE_KAPPA: f64 = 1e-8;

fn solve_converged(problem: &Problem, params: &Params, kappa: f64) -> Value {
    let mut solver = ReferenceSolver::new(problem);
    if !solver.check_params(params) {
        // InvalidParams, as the fixed-iteration solve reports it
        let status = solver.solve_with(params, 1, kappa);
        return result_json(problem, params, &solver, &status, kappa, false);
    }
    let done = converge(problem, params, kappa);
    // Every round reached its tolerance or the round-off floor (which at a
    // small kappa is far above a fixed dual tolerance), and the point is Ok.
    let converged = done.converged && done.status.code == StatusCode::Ok;
    result_json(
        problem,
        params,
        &done.solver,
        &done.status,
        kappa,
        converged,
    )
}

fn solve(
    problem: &Problem,
    params: &Params,
    iterations: Option<usize>,
    kappa: Option<f64>,
) -> Value {
    let iterations = iterations.unwrap_or(problem.settings.iterations);
    let kappa = kappa.unwrap_or(problem.settings.kappa);
    let mut solver = ReferenceSolver::new(problem);
    let status = solver.solve_with(params, iterations, kappa);
    result_json(problem, params, &solver, &status, kappa, status.converged)
}

fn result_json(
    problem: &Problem,
    params: &Params,
    solver: &ReferenceSolver,
    status: &Status,
    kappa: f64,
    converged: bool,
) -> Value {
    let objective = export_qp(problem, params).objective_at(solver.z(), solver.slacks());
    let vectors = |v: Vec<nalgebra::DVector<f64>>| -> Vec<Vec<f64>> {
        v.iter().map(|x| x.iter().copied().collect()).collect()
    };
    json!({
        "status": outcome(status),
        "converged": converged,
        "objective": objective,
        "iterations": status.iterations,
        "primal_residual": status.primal_residual,
        "dual_residual": status.dual_residual,
        "start_residual": status.start_residual,
        "line_search_capped": status.line_search_capped,
        "finite": status.finite,
        "factored": status.factored,
        "gap_bound": status.gap_bound,
        "kappa": kappa,
        "x": vectors(solver.states()),
        "du": vectors(solver.inputs()),
        "slacks": solver.slacks().iter().copied().collect::<Vec<_>>(),
    })
}
