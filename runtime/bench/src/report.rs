//! The bench's output: the timing table of medians and ratios (or its
//! JSON), and its derived figures: planar / (2 x axis), us per horizon step
//! on the axis model, instructions per counted flop, the 900 MHz estimate;
//! the closed-loop tables: cost over exact MPC's, the plant's hard-bound
//! violations and the time per step, and the K sweep.

use std::fmt::Write as _;

use serde::Serialize;

use super::factorizations::FactorizationRow;
use super::problems::ProblemId;
use super::quality::{Outcome, ProblemLoops, SWEEP};
use super::solvers::SolverId;

/// One row of the table (and of the JSON).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub problem: String,
    pub horizon: usize,
    pub solver: String,
    /// Median time of one MPC step.
    pub median_us: f64,
    /// Clarabel's solve-only median on the same problem over this row's.
    pub speedup_vs_clarabel: f64,
    /// Largest violation of any inequality row (soft ones without their
    /// slack), over the steps of the first round.
    pub max_violation: f64,
    /// The same over the hard inequality rows.
    pub hard_violation: f64,
    /// Largest residual of the equalities (dynamics, terminal rows).
    pub equality_residual: f64,
    /// Instructions per step under callgrind (null when not counted).
    pub instructions_per_solve: Option<f64>,
    #[serde(skip)]
    pub id: ProblemId,
    #[serde(skip)]
    pub solver_id: SolverId,
    /// Counted steps behind the median.
    #[serde(skip)]
    pub samples: usize,
    /// The generated solver's counted flops per solve (generated rows only).
    #[serde(skip)]
    pub flops_per_solve: Option<usize>,
}

/// One row of the closed-loop tables (and of the JSON's `closed_loop`).
#[derive(Debug, Clone, Serialize)]
pub struct LoopRow {
    pub problem: String,
    pub horizon: usize,
    pub solver: String,
    /// Newton iterations per step of a K-sweep row; null for the solver's
    /// own setting.
    pub iterations: Option<usize>,
    /// The closed-loop cost over exact MPC's.
    pub cost_over_exact: f64,
    /// The share of the soft rows' penalties in this loop's cost.
    pub soft_penalty_share: f64,
    /// Largest excess of the plant over the hard bounds on the applied
    /// input (or its rate); null when the model has none.
    pub hard_input_violation: Option<f64>,
    /// The same over the hard bounds on the other states.
    pub hard_state_violation: Option<f64>,
    /// Median time of one step in the loop.
    pub median_us: f64,
    /// Steps whose solver reported missing its own stopping rule.
    pub failed_steps: usize,
    #[serde(skip)]
    pub id: ProblemId,
    /// The spec's K (the K-sweep column it marks).
    #[serde(skip)]
    pub spec_iterations: usize,
}

/// The name of exact MPC's row.
pub const EXACT: &str = "clarabel-exact";

/// The rows of one problem's loops: exact MPC, the table's, the K sweep's.
pub fn loop_rows(id: ProblemId, spec_iterations: usize, loops: &ProblemLoops) -> Vec<LoopRow> {
    let row = |solver: String, iterations: Option<usize>, o: &Outcome| LoopRow {
        problem: id.model().into(),
        horizon: id.horizon(),
        solver,
        iterations,
        cost_over_exact: o.cost / loops.exact.cost,
        soft_penalty_share: o.penalty / o.cost,
        hard_input_violation: o.input_violation,
        hard_state_violation: o.state_violation,
        median_us: o.median_us(),
        failed_steps: o.failed_steps,
        id,
        spec_iterations,
    };
    let mut rows = vec![row(EXACT.into(), None, &loops.exact)];
    rows.extend(loops.table.iter().map(|(s, o)| row(s.name(), None, o)));
    rows.extend(
        loops
            .sweep
            .iter()
            .map(|(k, o)| row(SolverId::GeneratedRust.name(), Some(*k), o)),
    );
    rows
}

/// `{"rows": [...], "factorizations": [...], "closed_loop": [...]}`.
#[derive(Serialize)]
struct Json<'a> {
    rows: &'a [Row],
    factorizations: &'a [FactorizationRow],
    closed_loop: &'a [LoopRow],
}

pub fn json(rows: &[Row], factorizations: &[FactorizationRow], closed_loop: &[LoopRow]) -> String {
    let json = Json {
        rows,
        factorizations,
        closed_loop,
    };
    serde_json::to_string_pretty(&json).expect("rows serialise")
}

/// Single precision against double on the shipped specs: the median step
/// of the f64 and f32 solvers (generated Rust and C at -O2) from the timing
/// table's rows of the same run, and f32's time over f64's.
pub fn precision_text(rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "single precision against double (the shipped specs, median us per step from the rows above):"
    );
    let _ = writeln!(
        out,
        "{:<15} {:>3}  {:>9} {:>9} {:>9}   {:>9} {:>9} {:>9}",
        "problem", "T", "rust f64", "rust f32", "f32/f64", "c-O2 f64", "c-O2 f32", "f32/f64"
    );
    for problem in ProblemId::SHIPPED {
        let pairs = [
            (SolverId::GeneratedRust, SolverId::F32Rust),
            (SolverId::GeneratedC(2), SolverId::F32C),
        ];
        let cells: Vec<String> = pairs
            .iter()
            .map(|&(double, single)| {
                let (d, s) = (find(rows, problem, double), find(rows, problem, single));
                let us = |r: Option<&Row>| r.map_or("-".into(), |r| micros(r.median_us));
                let ratio = match (d, s) {
                    (Some(d), Some(s)) => number(s.median_us / d.median_us, 2),
                    _ => "-".into(),
                };
                format!("{:>9} {:>9} {:>9}", us(d), us(s), ratio)
            })
            .collect();
        if find(rows, problem, SolverId::F32Rust).is_none() {
            continue;
        }
        let _ = writeln!(
            out,
            "{:<15} {:>3}  {}   {}",
            problem.model(),
            problem.horizon(),
            cells[0],
            cells[1]
        );
    }
    out
}

/// A violation cell: `-` for a kind of bound the model does not have.
fn optional_violation(x: Option<f64>) -> String {
    x.map_or("-".into(), violation)
}

/// The closed-loop table and the K sweep, as text.
pub fn closed_loop_text(rows: &[LoopRow], notes: &[String]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<15} {:>3}  {:<18} {:>11} {:>7} {:>11} {:>11} {:>10}",
        "problem", "T", "solver", "cost/exact", "soft %", "hard u viol", "hard x viol", "median us"
    );
    let mut last = None;
    for r in rows.iter().filter(|r| r.iterations.is_none()) {
        if last.is_some() && last != Some(r.id) {
            out.push('\n');
        }
        last = Some(r.id);
        let _ = writeln!(
            out,
            "{:<15} {:>3}  {:<18} {:>11} {:>7} {:>11} {:>11} {:>10}",
            r.problem,
            r.horizon,
            r.solver,
            number(r.cost_over_exact, 4),
            number(100.0 * r.soft_penalty_share, 1),
            optional_violation(r.hard_input_violation),
            optional_violation(r.hard_state_violation),
            micros(r.median_us),
        );
    }

    let ks: Vec<usize> = SWEEP.collect();
    let _ = writeln!(
        out,
        "\nclosed-loop cost over exact MPC's, generated Rust at K Newton iterations per step \
         (* the spec's K); the largest hard violation by the plant over every K:"
    );
    let header: Vec<String> = ks
        .iter()
        .map(|k| format!("{:>7}", format!("K={k}")))
        .collect();
    let _ = writeln!(
        out,
        "{:<15} {:>3} {}  {:>9}",
        "problem",
        "T",
        header.join(""),
        "hard viol"
    );
    let mut problems: Vec<ProblemId> = Vec::new();
    for r in rows {
        if !problems.contains(&r.id) {
            problems.push(r.id);
        }
    }
    for id in problems {
        let sweep: Vec<&LoopRow> = rows
            .iter()
            .filter(|r| r.id == id && r.iterations.is_some())
            .collect();
        let Some(first) = sweep.first() else {
            continue;
        };
        let cells: Vec<String> = ks
            .iter()
            .map(|k| {
                let cell = sweep
                    .iter()
                    .find(|r| r.iterations == Some(*k))
                    .map_or("-".into(), |r| number(r.cost_over_exact, 3));
                let mark = if *k == first.spec_iterations { "*" } else { "" };
                format!("{:>7}", format!("{cell}{mark}"))
            })
            .collect();
        let worst = sweep
            .iter()
            .flat_map(|r| [r.hard_input_violation, r.hard_state_violation])
            .flatten()
            .fold(0.0f64, f64::max);
        let _ = writeln!(
            out,
            "{:<15} {:>3} {}  {:>9}",
            first.problem,
            first.horizon,
            cells.join(""),
            violation(worst)
        );
    }
    if !notes.is_empty() {
        let _ = writeln!(out);
        for note in notes {
            let _ = writeln!(out, "{note}");
        }
    }
    out
}

/// Fill in `speedup_vs_clarabel` from each problem's Clarabel solve-only row.
pub fn set_speedups(rows: &mut [Row]) {
    let clarabel: Vec<(ProblemId, f64)> = rows
        .iter()
        .filter(|r| r.solver_id == SolverId::Clarabel)
        .map(|r| (r.id, r.median_us))
        .collect();
    for row in rows.iter_mut() {
        row.speedup_vs_clarabel = clarabel
            .iter()
            .find(|(id, _)| *id == row.id)
            .map_or(f64::NAN, |(_, c)| c / row.median_us);
    }
}

fn find(rows: &[Row], id: ProblemId, solver: SolverId) -> Option<&Row> {
    rows.iter().find(|r| r.id == id && r.solver_id == solver)
}

fn number(x: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{x:.decimals$}")
    } else {
        "-".into()
    }
}

/// A median time in us: two decimals below 100, none above.
pub fn micros(x: f64) -> String {
    number(x, if x < 100.0 { 2 } else { 0 })
}

fn violation(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_finite() {
        format!("{x:.1e}")
    } else {
        "inf".into()
    }
}

/// The table and the derived figures, as text.
pub fn text(rows: &[Row], notes: &[String]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<15} {:>3}  {:<22} {:>10} {:>11} {:>9} {:>9} {:>9} {:>12} {:>10}",
        "problem",
        "T",
        "solver",
        "median us",
        "x Clarabel",
        "max viol",
        "hard viol",
        "eq resid",
        "instr/step",
        "instr/flop"
    );
    let mut last = None;
    for r in rows {
        if last.is_some() && last != Some(r.id) {
            out.push('\n');
        }
        last = Some(r.id);
        let per_flop = match (r.instructions_per_solve, r.flops_per_solve) {
            (Some(i), Some(f)) => number(i / f as f64, 2),
            _ => "".into(),
        };
        let _ = writeln!(
            out,
            "{:<15} {:>3}  {:<22} {:>10} {:>11} {:>9} {:>9} {:>9} {:>12} {:>10}",
            r.problem,
            r.horizon,
            r.solver,
            micros(r.median_us),
            format!("{}x", number(r.speedup_vs_clarabel, 1)),
            violation(r.max_violation),
            violation(r.hard_violation),
            violation(r.equality_residual),
            r.instructions_per_solve
                .map_or(String::new(), |i| format!("{i:.0}")),
            per_flop,
        );
    }

    let generated = [
        SolverId::GeneratedRust,
        SolverId::GeneratedC(2),
        SolverId::GeneratedC(3),
    ];
    let _ = writeln!(
        out,
        "\nplanar / (2 x axis) at T = 20 (the paper's dense code: 26 ms / 12 ms = 2.2):"
    );
    for solver in generated
        .into_iter()
        .chain([SolverId::Reference, SolverId::Clarabel])
    {
        if let (Some(p), Some(a)) = (
            find(rows, ProblemId::Planar, solver),
            find(rows, ProblemId::AxisT20, solver),
        ) {
            let mut line = format!(
                "  {:<16} time {:.2}",
                solver.name(),
                p.median_us / (2.0 * a.median_us)
            );
            if let (Some(pi), Some(ai)) = (p.instructions_per_solve, a.instructions_per_solve) {
                let _ = write!(line, ", instructions {:.2}", pi / (2.0 * ai));
            }
            let _ = writeln!(out, "{line}");
        }
    }

    let axis = [
        ProblemId::AxisT10,
        ProblemId::AxisT20,
        ProblemId::AxisT30,
        ProblemId::AxisT60,
    ];
    let _ = writeln!(
        out,
        "\ncost per horizon step on the axis model, us / T (linear in T: flat along the row):"
    );
    let _ = writeln!(
        out,
        "  {:<16} {:>8} {:>8} {:>8} {:>8}   (T=60)/(T=10)",
        "solver", "T=10", "T=20", "T=30", "T=60"
    );
    for solver in SolverId::ALL
        .into_iter()
        .filter(|s| !s.is_variant() && !s.is_f32())
    {
        let per_t: Vec<Option<f64>> = axis
            .iter()
            .map(|&id| find(rows, id, solver).map(|r| r.median_us / id.horizon() as f64))
            .collect();
        if per_t.iter().all(Option::is_none) {
            continue;
        }
        let cells: Vec<String> = per_t
            .iter()
            .map(|v| format!("{:>8}", v.map_or("-".into(), |v| number(v, 3))))
            .collect();
        let ratio = match (per_t[0], per_t[3]) {
            (Some(a), Some(b)) => number(b / a, 2),
            _ => "-".into(),
        };
        let _ = writeln!(out, "  {:<16} {}   {ratio}", solver.name(), cells.join(" "));
    }

    if let Some(r) = find(rows, ProblemId::AxisT20, SolverId::GeneratedRust) {
        let _ = writeln!(
            out,
            "\naxis model, T = 20, generated Rust: {:.2} us per step, {:.0}x Clarabel solve-only \
             (target >= 30x, goal 100x){}",
            r.median_us,
            r.speedup_vs_clarabel,
            match (r.instructions_per_solve, r.flops_per_solve) {
                (Some(i), Some(f)) => format!(
                    ", {:.2} instructions per counted flop (target <= 2)",
                    i / f as f64
                ),
                _ => String::new(),
            }
        );
        if let Some(t) = find(rows, ProblemId::AxisT20, SolverId::TinympcDefault) {
            let _ = writeln!(
                out,
                "  tinympc-rs at its defaults: {:.2} us, largest violation {} (hard rows {}); \
                 generated Rust: hard rows {}",
                t.median_us,
                violation(t.max_violation),
                violation(t.hard_violation),
                violation(r.hard_violation)
            );
        }
    }

    let estimate: Vec<String> = [SolverId::GeneratedC(2), SolverId::GeneratedC(3)]
        .into_iter()
        .filter_map(|solver| {
            let axis = find(rows, ProblemId::AxisT20, solver)?.instructions_per_solve?;
            let planar = find(rows, ProblemId::Planar, solver)?.instructions_per_solve?;
            Some(format!(
                "  {:<16} decoupled (2 x axis): {:.2} ms (paper: 12 ms mean); combined (planar): \
                 {:.2} ms (paper: 26 ms mean)",
                solver.name(),
                2.0 * axis / 900e6 * 1e3,
                planar / 900e6 * 1e3
            ))
        })
        .collect();
    if !estimate.is_empty() {
        let _ = writeln!(
            out,
            "\none step at 900 MHz, an ESTIMATE (not a measurement): x86-64 instructions per step \
             at one instruction per cycle, as if the paper's PowerPC ran as many instructions:"
        );
        for line in estimate {
            let _ = writeln!(out, "{line}");
        }
    }

    if !notes.is_empty() {
        let _ = writeln!(out);
        for note in notes {
            let _ = writeln!(out, "{note}");
        }
    }
    out
}
