//! What folding the model buys (issue 20 item 4): the axis and Crazyflie
//! solvers with A and B fixed by the spec (folded into the code), against
//! the same solvers with `[model] runtime = ["a", "b"]`, one per solve and
//! one per stage (`time_varying = true`), on the spec's default parameters
//! (the nominal model, so every variant takes the same iterations). Per
//! solve: flops of the description, instructions on the host (callgrind,
//! `--toggle-collect=<name>_solve`, when valgrind runs) and host time of
//! the emitted C at -O2.
//!
//!     cargo run --release -p fastmpc-codegen --example runtime_cost [-- --json]
//!
//! Prints a Markdown table, or with `--json` the rows as JSON, from which
//! `fastmpc-measure runtime-cost` writes the table of docs/measurements.md.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use fastmpc_codegen::describe::{self, Options};
use fastmpc_codegen::emit::c;
use fastmpc_codegen::pipeline::Accepted;
use fastmpc_codegen::spec::model::runtime_entries;
use fastmpc_codegen::spec::problem::{DiscreteModel, Problem, Runtime};

/// Solves timed per variant on the host.
const TIMED_SOLVES: u32 = 20_000;
/// Solves counted by callgrind.
const COUNTED_SOLVES: u32 = 50;

/// `problem` with its A and B at run time (one per solve, or per stage).
fn with_runtime_model(problem: &Problem, time_varying: bool) -> Problem {
    let axes = problem.axes;
    // One axis as written: the top-left block of the stacked model (and,
    // in input-rate form, the B block of the augmented A).
    let nxa = problem.nx() / axes;
    let nua = problem.nu() / axes;
    let n = if problem.input_rate { nxa - nua } else { nxa };
    let a = problem.model.a.view((0, 0), (n, n)).into_owned();
    let b = if problem.input_rate {
        problem.model.a.view((0, n), (n, nua)).into_owned()
    } else {
        problem.model.b.view((0, 0), (n, nua)).into_owned()
    };
    let written = DiscreteModel {
        c: problem
            .model
            .c
            .view((0, 0), (problem.ny() / axes, n))
            .into_owned(),
        a: a.clone(),
        b: b.clone(),
    };
    let mut rt = Runtime {
        a: true,
        b: true,
        time_varying,
        axis_nx: n,
        axis_nu: nua,
        pattern_a: a.transpose().iter().map(|&x| x != 0.0).collect(),
        pattern_b: b.transpose().iter().map(|&x| x != 0.0).collect(),
        nominal_a: a,
        nominal_b: b,
        ..Runtime::default()
    };
    let (ea, eb) = runtime_entries(&written, &rt, problem.input_rate, axes);
    rt.a_entries = ea;
    rt.b_entries = eb;
    let mut p = problem.clone();
    p.name = format!(
        "{}_{}",
        problem.name,
        if time_varying { "ab_stage" } else { "ab_solve" }
    );
    p.runtime = rt;
    p
}

/// Instructions per solve under callgrind, when valgrind runs.
fn callgrind(example: &Path, name: &str, dir: &Path) -> Option<f64> {
    let out = dir.join("callgrind.out");
    let status = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--toggle-collect={name}_solve"))
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(example)
        .arg(COUNTED_SOLVES.to_string())
        .output()
        .ok()?;
    if !status.status.success() {
        return None;
    }
    let text = std::fs::read_to_string(&out).ok()?;
    let total: f64 = text
        .lines()
        .find_map(|l| {
            l.strip_prefix("totals: ")
                .or_else(|| l.strip_prefix("summary: "))
        })?
        .trim()
        .parse()
        .ok()?;
    Some(total / f64::from(COUNTED_SOLVES))
}

fn main() {
    let json = std::env::args().skip(1).any(|a| a == "--json");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scratch = std::env::temp_dir().join("fastmpc-runtime-cost");
    let _ = std::fs::remove_dir_all(&scratch);
    let mut rows = Vec::new();
    for model in ["ardrone_axis", "crazyflie"] {
        let spec = root.join(format!("generated/models/{model}.toml"));
        let folded = fastmpc_codegen::spec::load(&spec).unwrap_or_else(|e| panic!("{e}"));
        for (what, problem) in [
            ("folded", folded.clone()),
            ("run time, per solve", with_runtime_model(&folded, false)),
            ("run time, per stage", with_runtime_model(&folded, true)),
        ] {
            let program = describe::describe(&problem, Options::default())
                .unwrap_or_else(|e| panic!("{}: {e}", problem.name));
            let flops = program.flops(program.layout.solve);
            let factorization = program.factorization.name();
            let accepted = Accepted { problem, program };
            let name = accepted.problem.name.clone();
            let dir = scratch.join(&name);
            accepted
                .write_c_folder(&c::Config::new(format!("{model}.toml")), &dir)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let example = dir.join("example");
            let built = Command::new("cc")
                .args(["-O2", "-ffp-contract=off", "-std=c99", "-o"])
                .arg(&example)
                .arg(dir.join(format!("{name}.c")))
                .arg(dir.join("example_main.c"))
                .arg("-lm")
                .status()
                .expect("cc runs");
            assert!(built.success(), "{name}: cc failed");
            let clock = Instant::now();
            let ran = Command::new(&example)
                .arg(TIMED_SOLVES.to_string())
                .output()
                .expect("the example runs");
            let micros = clock.elapsed().as_secs_f64() * 1e6 / f64::from(TIMED_SOLVES);
            assert!(ran.status.success(), "{name}: the example failed");
            rows.push(serde_json::json!({
                "solver": model,
                "model": what,
                "factorization": factorization,
                "flops_per_solve": flops,
                "host_instructions_per_solve": callgrind(&example, &name, &dir),
                "host_micros_per_solve": micros,
            }));
        }
    }
    if json {
        let out = serde_json::json!({
            "timed_solves": TIMED_SOLVES,
            "counted_solves": COUNTED_SOLVES,
            "compiler": "cc -O2 -ffp-contract=off",
            "rows": rows,
        });
        println!("{out:#}");
        return;
    }
    println!(
        "| solver | A, B | factorisation | flops per solve | host instructions per solve | host time per solve (us) |"
    );
    println!("|---|---|---|---:|---:|---:|");
    for r in &rows {
        let instructions = r["host_instructions_per_solve"]
            .as_f64()
            .map_or("(no valgrind)".to_string(), |i| format!("{i:.0}"));
        println!(
            "| {} | {} | {} | {} | {instructions} | {:.2} |",
            r["solver"].as_str().unwrap_or_default(),
            r["model"].as_str().unwrap_or_default(),
            r["factorization"].as_str().unwrap_or_default(),
            r["flops_per_solve"],
            r["host_micros_per_solve"].as_f64().unwrap_or(f64::NAN),
        );
    }
}
