//! Schur against Riccati on every shipped spec: the counted flops and
//! divisions of one Newton iteration of each factorisation, the median step
//! of each (generated Rust and C at -O2, from the timing table's rows of the
//! same run) and the one `[solver] factorization = "auto"` picks.

use std::fmt::Write as _;

use fastmpc_codegen::describe::{Program, cost};
use fastmpc_codegen::spec::problem::Factorization;
use serde::Serialize;

use super::problems::ProblemId;
use super::report::{Row, micros};
use super::solvers::SolverId;

/// The two factorisations, in table order.
pub const BOTH: [Factorization; 2] = [Factorization::Schur, Factorization::Riccati];

/// One factorisation of one shipped spec. Both apply to every shipped spec
/// (`runtime/bench/build.rs` fails on a variant that does not describe).
#[derive(Debug, Clone, Serialize)]
pub struct Side {
    pub flops_per_iteration: usize,
    pub divisions_per_iteration: usize,
    /// What the host's cost model predicts for a solve (us), and the
    /// Cortex-M4F's (instructions) (`fastmpc_codegen::describe::cost`).
    pub predicted_us: f64,
    pub predicted_m4f_instructions: f64,
    /// Median step of the generated Rust and of the C at -O2 (us).
    pub rust_us: Option<f64>,
    pub c_o2_us: Option<f64>,
}

/// One row of the table (and of the JSON's `factorizations`).
#[derive(Debug, Clone, Serialize)]
pub struct FactorizationRow {
    pub problem: String,
    pub horizon: usize,
    pub schur: Side,
    pub riccati: Side,
    /// What `auto` picks for the spec as it is (`"schur"` or `"riccati"`).
    pub auto: String,
}

/// The table's rows for the shipped problems among `rows` (the timing table).
pub fn rows(rows: &[Row]) -> Result<Vec<FactorizationRow>, String> {
    let mut out = Vec::new();
    for problem in ProblemId::SHIPPED {
        if !rows.iter().any(|r| r.id == problem) {
            continue;
        }
        let [schur, riccati] = [side(rows, problem, BOTH[0])?, side(rows, problem, BOTH[1])?];
        out.push(FactorizationRow {
            problem: problem.model().into(),
            horizon: problem.horizon(),
            schur,
            riccati,
            auto: problem.auto_factorization()?.name().into(),
        });
    }
    Ok(out)
}

fn side(rows: &[Row], problem: ProblemId, f: Factorization) -> Result<Side, String> {
    let median = |solver: SolverId| {
        rows.iter()
            .find(|r| r.id == problem && r.solver_id == solver)
            .map(|r| r.median_us)
    };
    let program = problem.describe_variant(f)?;
    let flops = SolverId::FactoredRust(f)
        .flops(problem)
        .ok_or_else(|| super::solvers::rust::no_variant(problem, f))?;
    Ok(Side {
        flops_per_iteration: flops.iteration,
        divisions_per_iteration: divisions_per_iteration(&program),
        predicted_us: cost::HOST.predict(&program, program.layout.solve) / 1000.0,
        predicted_m4f_instructions: cost::CORTEX_M4F.predict(&program, program.layout.solve),
        rust_us: median(SolverId::FactoredRust(f)),
        c_o2_us: median(SolverId::FactoredC(f)),
    })
}

/// Divisions of one Newton iteration, counted as the description counts
/// its flops ([`Program::counts`]).
pub fn divisions_per_iteration(program: &Program) -> usize {
    program.counts(program.layout.iterate).divisions
}

/// The table as text.
pub fn text(rows: &[FactorizationRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Schur against Riccati (the shipped specs with `[solver] factorization` named; \
         flops and divisions per Newton iteration, median us per step from the rows above):"
    );
    let _ = writeln!(
        out,
        "{:<15} {:>3}  {:<8} {:>11} {:>9} {:>9} {:>9} {:>9}   auto",
        "problem", "T", "factor", "flops/iter", "div/iter", "pred. us", "rust us", "c-O2 us"
    );
    for r in rows {
        for (f, side) in [("schur", &r.schur), ("riccati", &r.riccati)] {
            let picked = if r.auto == f { "<- auto" } else { "" };
            let _ = writeln!(
                out,
                "{:<15} {:>3}  {:<8} {:>11} {:>9} {:>9} {:>9} {:>9}   {picked}",
                r.problem,
                r.horizon,
                f,
                side.flops_per_iteration,
                side.divisions_per_iteration,
                micros(side.predicted_us),
                side.rust_us.map_or("-".into(), micros),
                side.c_o2_us.map_or("-".into(), micros)
            );
        }
    }
    out
}
