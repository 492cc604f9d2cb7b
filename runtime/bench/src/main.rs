//! `fastmpc-bench`: the benchmark of the generated Fast MPC solvers. One MPC
//! step (K Newton iterations from a warm start) of the generated solvers
//! (Rust, and C at gcc -O2 and -O3) against the reference solver, Clarabel,
//! OSQP (the `osqp` feature) and tinympc-rs on the same problems, with
//! instructions counted under callgrind where valgrind exists; and the
//! closed-loop quality each solver gets on every shipped model.
//!
//! - [`problems`]: the bench problems (the axis model at T = 10, 20, 30, 60,
//!   the planar model at T = 20, the masses at T = 30, the quadrotor at
//!   T = 10 and 20) and their specs, the shipped ones also with each
//!   factorisation named (`<name>_schur`, `<name>_riccati`);
//! - [`instances`]: each problem's closed-loop scenario, and the sequence of
//!   realistic instances every solver of the timing table replays in order
//!   (so its warm start is its own solution of the previous step);
//! - [`solvers`]: one [`solvers::StepSolver`] per row of the table;
//! - [`timing`]: the interleaved measurement, medians;
//! - [`callgrind`]: instructions per step under valgrind;
//! - [`quality`]: each solver closing its own loop, the K sweep;
//! - [`report`]: the tables, the JSON and the derived ratios;
//! - [`factorizations`]: Schur against Riccati on the shipped specs.

use std::process::ExitCode;

use clap::Parser;

mod callgrind;
mod factorizations;
mod generated;
mod instances;
mod problems;
mod quality;
mod report;
mod solvers;
mod timing;
mod violation;

use instances::{Instance, Scenario, closed_loop};
use problems::ProblemId;
use report::{LoopRow, Row};
use solvers::{SolverId, StepSolver};
use timing::Plan;

#[derive(Debug, Parser)]
#[command(
    name = "fastmpc-bench",
    version,
    about = "Time one MPC step of the generated solvers against the reference, Clarabel, OSQP and tinympc-rs"
)]
struct BenchArgs {
    /// A short run (for CI): fewer steps and rounds, callgrind on the axis model at T = 20 only.
    #[arg(long)]
    quick: bool,
    /// Print `{"rows": [...]}` instead of the table.
    #[arg(long)]
    json: bool,
    /// Do not count instructions with valgrind, even where it exists.
    #[arg(long)]
    no_callgrind: bool,
    /// Internal (what the bench runs under valgrind): run the measured steps
    /// of one solver on one problem and exit.
    #[arg(long, num_args = 2, value_names = ["SOLVER", "PROBLEM"])]
    callgrind_one: Option<Vec<String>>,
    /// Steps of the instance sequence (default: 200, quick: 30; with
    /// --callgrind-one the measured steps, default 40).
    #[arg(long)]
    steps: Option<usize>,
    /// Passes over the sequence (default: 5, quick: 2).
    #[arg(long)]
    rounds: Option<usize>,
    /// Run only this table (default: both).
    #[arg(long, value_enum)]
    only: Option<Table>,
}

/// The bench's two kinds of table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Table {
    /// One MPC step on a replayed sequence, every solver (with callgrind).
    Timing,
    /// Each solver closing its own loop, and the K sweep.
    ClosedLoop,
}

/// Steps one callgrind run measures.
const CALLGRIND_STEPS: usize = 40;
/// The same for the slow rows (Clarabel, tinympc at 500 iterations, ...).
const CALLGRIND_STEPS_SLOW: usize = 10;
/// Steps the C is checked against the generated Rust on, per problem.
const CHECKED_STEPS: usize = 50;

fn main() -> ExitCode {
    match run(&BenchArgs::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &BenchArgs) -> Result<(), String> {
    if let Some(names) = &args.callgrind_one {
        let [solver, problem] = names.as_slice() else {
            return Err("--callgrind-one: expected SOLVER PROBLEM".into());
        };
        return callgrind::run_measured(
            SolverId::from_name(solver)?,
            ProblemId::from_key(problem)?,
            args.steps.unwrap_or(CALLGRIND_STEPS).max(1),
        );
    }
    let steps = args
        .steps
        .unwrap_or(if args.quick { 30 } else { 200 })
        .max(2);
    let plan = Plan {
        rounds: args.rounds.unwrap_or(if args.quick { 2 } else { 5 }).max(1),
        block: 10,
    };

    let (mut rows, mut notes, mut factored) = (Vec::new(), Vec::new(), Vec::new());
    if args.only != Some(Table::ClosedLoop) {
        (rows, notes) = timing_table(args, steps, plan)?;
        factored = factorizations::rows(&rows)?;
    }
    let (mut loops, mut loop_notes) = (Vec::new(), Vec::new());
    if args.only != Some(Table::Timing) {
        (loops, loop_notes) = closed_loop_tables(steps, !args.quick)?;
    }

    if args.json {
        println!("{}", report::json(&rows, &factored, &loops));
        return Ok(());
    }
    if !rows.is_empty() {
        let samples = rows.iter().map(|r| r.samples).min().unwrap_or(0);
        println!(
            "fastmpc-bench: one MPC step (the spec's Newton iterations, warm-started) per row; \
             median over {samples} steps ({steps}-step closed loop x {} rounds, solvers interleaved)\n",
            plan.rounds
        );
        print!("{}", report::text(&rows, &notes));
        print!("\n{}", factorizations::text(&factored));
        print!("\n{}", report::precision_text(&rows));
    }
    if !loops.is_empty() {
        println!(
            "\nclosed loops: each solver closes its own {steps}-step loop (the same plant, start \
             and disturbances); cost over exact MPC's (Clarabel at 1e-10 closing the loop)\n"
        );
        print!("{}", report::closed_loop_text(&loops, &loop_notes));
    }
    Ok(())
}

/// The timing table: every solver replays each problem's sequence.
fn timing_table(
    args: &BenchArgs,
    steps: usize,
    plan: Plan,
) -> Result<(Vec<Row>, Vec<String>), String> {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for problem in ProblemId::ALL {
        eprintln!(
            "bench: {} ({steps} steps x {} rounds)",
            problem.key(),
            plan.rounds
        );
        let spec = problem.load()?;
        let instances = closed_loop(problem, &spec, steps);
        notes.extend(check_c_against_rust(problem, &spec, &instances)?);

        let mut ids = Vec::new();
        let mut benches: Vec<Box<dyn StepSolver>> = Vec::new();
        for id in SolverId::ALL {
            match solvers::make(id, problem) {
                Ok(mut bench) => {
                    bench
                        .prepare(&spec, &instances)
                        .map_err(|e| format!("{} on {}: {e}", id.name(), problem.key()))?;
                    ids.push(id);
                    benches.push(bench);
                }
                Err(why) if id == SolverId::Osqp && problem == ProblemId::AxisT10 => {
                    notes.push(format!("osqp: not run: {why}"));
                }
                Err(_) => {}
            }
        }
        let measured = timing::measure(&spec, &instances, &mut benches, plan);
        for (id, m) in ids.into_iter().zip(measured) {
            rows.push(Row {
                problem: problem.model().into(),
                horizon: problem.horizon(),
                solver: id.name(),
                median_us: m.median_us(),
                speedup_vs_clarabel: f64::NAN,
                max_violation: m.violation.all,
                hard_violation: m.violation.hard,
                equality_residual: m.violation.equality,
                instructions_per_solve: None,
                id: problem,
                solver_id: id,
                samples: m.seconds.len(),
                flops_per_solve: id.flops(problem).map(|f| f.solve),
            });
        }
    }
    report::set_speedups(&mut rows);

    if args.no_callgrind {
        notes.push("instructions: not counted (--no-callgrind)".into());
    } else if !callgrind::available() {
        notes.push("instructions: not counted: valgrind not found".into());
    } else {
        count_instructions(&mut rows, args.quick)?;
        notes.push(format!(
            "instructions: valgrind --tool=callgrind, {CALLGRIND_STEPS} warm-started steps per row \
             ({CALLGRIND_STEPS_SLOW} for the slow rows), only inside the measured steps"
        ));
    }
    Ok((rows, notes))
}

/// The closed-loop tables on every shipped model: each solver of the
/// timing table but `clarabel+setup` (the same loop as `clarabel`) and the
/// factorisation variants (the same Newton step as `generated-rust`; the
/// f32 solvers stay, since their roundings are their own) closes
/// its own loop, and the generated Rust at K = 2..10 (with
/// `check_reference`, the reference at the same K beside it).
fn closed_loop_tables(
    steps: usize,
    check_reference: bool,
) -> Result<(Vec<LoopRow>, Vec<String>), String> {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for problem in ProblemId::SHIPPED {
        eprintln!("bench: closed loops on {} ({steps} steps)", problem.key());
        let spec = problem.load()?;
        let scenario = Scenario::new(problem, &spec, steps);
        let table: Vec<(SolverId, Box<dyn StepSolver>)> = SolverId::ALL
            .into_iter()
            .filter(|id| *id != SolverId::ClarabelSetup && !id.is_variant())
            .filter_map(|id| solvers::make(id, problem).ok().map(|s| (id, s)))
            .collect();
        let loops = quality::run_problem(problem, &spec, &scenario, table, check_reference)
            .map_err(|e| format!("closed loops on {}: {e}", problem.key()))?;
        rows.extend(report::loop_rows(problem, spec.settings.iterations, &loops));
        if loops.exact.failed_steps > 0 {
            notes.push(format!(
                "{}: exact MPC's Clarabel did not report `Solved` at {} of {steps} steps",
                problem.key(),
                loops.exact.failed_steps
            ));
        }
        if let Some(d) = loops.reference_difference {
            notes.push(format!(
                "check {}: the reference at K = {}..{} closes the generated Rust's loops, \
                 largest difference of the plant's states {d:.1e}",
                problem.key(),
                quality::SWEEP.start(),
                quality::SWEEP.end()
            ));
        }
    }
    Ok((rows, notes))
}

/// The generated C (both levels) and the generated Rust agree on the bench
/// instances (they print one solver description; bit for bit expected with
/// -ffp-contract=off): catches a params layout the FFI gets wrong. On the
/// shipped specs also each factorisation variant's C at -O2 and its Rust,
/// the spec as it is and the variant of `auto`'s pick, and the f32 C and the
/// f32 Rust; Schur and Riccati (one Newton step, other roundings), and f32
/// and f64, only report their difference.
fn check_c_against_rust(
    problem: ProblemId,
    spec: &fastmpc_codegen::Problem,
    instances: &[Instance],
) -> Result<Vec<String>, String> {
    let steps = instances.len().min(CHECKED_STEPS);
    let mut pairs = vec![
        (SolverId::GeneratedRust, SolverId::GeneratedC(2)),
        (SolverId::GeneratedRust, SolverId::GeneratedC(3)),
    ];
    if problem.is_shipped() {
        let auto = problem.auto_factorization()?;
        pairs.push((SolverId::GeneratedRust, SolverId::FactoredRust(auto)));
        for f in factorizations::BOTH {
            pairs.push((SolverId::FactoredRust(f), SolverId::FactoredC(f)));
        }
        pairs.push((SolverId::F32Rust, SolverId::F32C));
    }
    let mut worst: f64 = 0.0;
    for (a, b) in pairs {
        let (diff, index) = largest_difference(problem, spec, instances, steps, a, b)?;
        if diff.is_nan() || diff > 1e-12 {
            return Err(format!(
                "{}: {} differs from {} at step {index} by {diff:.3e} (relative): the FFI \
                 params layout or the build is wrong",
                problem.key(),
                b.name(),
                a.name()
            ));
        }
        worst = worst.max(diff);
    }
    let mut notes = vec![format!(
        "check {}: generated C (-O2, -O3) = generated Rust{} on {steps} steps, largest relative \
         difference {worst:.1e}",
        problem.key(),
        if problem.is_shipped() {
            ", each factorisation's C -O2 = its Rust, the spec = its variant of auto's pick, \
             the f32 C = the f32 Rust,"
        } else {
            ""
        }
    )];
    if problem.is_shipped() {
        let [schur, riccati] = factorizations::BOTH.map(SolverId::FactoredRust);
        let (diff, _) = largest_difference(problem, spec, instances, steps, schur, riccati)?;
        notes.push(format!(
            "check {}: Schur and Riccati (the same Newton step, other roundings) differ by at \
             most {diff:.1e} (relative) on {steps} steps",
            problem.key()
        ));
        let (single, double) = (SolverId::F32Rust, SolverId::GeneratedRust);
        let (diff, _) = largest_difference(problem, spec, instances, steps, double, single)?;
        notes.push(format!(
            "check {}: the f32 solver differs from the f64 one by at most {diff:.1e} (relative) \
             on {steps} steps (each warm-started by itself)",
            problem.key()
        ));
    }
    Ok(notes)
}

/// The largest difference of `z` between rows `a` and `b` over the first
/// `steps` instances (each warm-started from its own previous step),
/// relative to `a`'s largest entry (at least 1), and the step where it is.
fn largest_difference(
    problem: ProblemId,
    spec: &fastmpc_codegen::Problem,
    instances: &[Instance],
    steps: usize,
    a: SolverId,
    b: SolverId,
) -> Result<(f64, usize), String> {
    let mut a = solvers::make(a, problem)?;
    let mut b = solvers::make(b, problem)?;
    a.prepare(spec, instances)?;
    b.prepare(spec, instances)?;
    let mut worst = (0.0f64, 0);
    for index in 0..steps {
        a.step(index);
        b.step(index);
        let (za, zb) = (a.z(), b.z());
        let scale = za.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let diff = za
            .iter()
            .zip(&zb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale;
        if diff.is_nan() {
            return Ok((diff, index));
        }
        if diff > worst.0 {
            worst = (diff, index);
        }
    }
    Ok(worst)
}

/// Instructions per step for the generated rows (every problem; quick: the
/// axis model at T = 20, not its factorisation variants) and for every row of the axis model at T = 20 (not
/// in quick mode).
fn count_instructions(rows: &mut [Row], quick: bool) -> Result<(), String> {
    for row in rows.iter_mut() {
        let wanted = if quick {
            row.id == ProblemId::AxisT20 && row.solver_id.is_generated()
        } else {
            row.solver_id.is_generated() || row.id == ProblemId::AxisT20
        };
        if !wanted {
            continue;
        }
        let steps = if row.solver_id.is_generated() {
            CALLGRIND_STEPS
        } else {
            CALLGRIND_STEPS_SLOW
        };
        eprintln!("bench: callgrind {} on {}", row.solver, row.id.key());
        row.instructions_per_solve = Some(callgrind::instructions_per_step(
            row.solver_id,
            row.id,
            steps,
        )?);
    }
    Ok(())
}
