//! Instructions per MPC step, counted by valgrind's callgrind.
//!
//! The bench runs itself under `valgrind --tool=callgrind` in a special mode
//! (`fastmpc-bench --callgrind-one SOLVER PROBLEM --steps N`): it builds the
//! instance sequence and the one solver, makes the cold first step, then runs
//! the N warm-started steps inside [`fastmpc_bench_measured_steps`].
//! Collection is on only inside that function (`--toggle-collect`), so the
//! count is exactly those steps' instructions (all of them: the solver's
//! code, libm, and for Clarabel its allocations), and divided by N.

use std::path::Path;
use std::process::Command;

use super::instances::closed_loop;
use super::problems::ProblemId;
use super::solvers::{self, SolverId, StepSolver};

/// The function whose instructions are counted (not mangled, so callgrind
/// finds it by this name).
const MEASURED: &str = "fastmpc_bench_measured_steps";

/// Steps `first..first + count` of the prepared sequence. Only what runs in
/// here is counted.
#[unsafe(no_mangle)]
#[inline(never)]
pub fn fastmpc_bench_measured_steps(solver: &mut dyn StepSolver, first: usize, count: usize) {
    for index in first..first + count {
        solver.step(index);
    }
}

/// The child's side: `steps` measured steps of `solver` on `problem`.
pub fn run_measured(solver: SolverId, problem: ProblemId, steps: usize) -> Result<(), String> {
    let spec = problem.load()?;
    let instances = closed_loop(problem, &spec, steps + 1);
    let mut bench = solvers::make(solver, problem)?;
    bench.prepare(&spec, &instances)?;
    bench.reset();
    bench.step(0);
    fastmpc_bench_measured_steps(bench.as_mut(), 1, steps);
    Ok(())
}

/// Whether `valgrind` runs here.
pub fn available() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Instructions per step of `solver` on `problem`, over `steps` steps, from a
/// callgrind run of this executable.
pub fn instructions_per_step(
    solver: SolverId,
    problem: ProblemId,
    steps: usize,
) -> Result<f64, String> {
    let exe = std::env::current_exe().map_err(|e| format!("the bench's own path: {e}"))?;
    let out = std::env::temp_dir().join(format!(
        "fastmpc-callgrind-{}-{}-{}.out",
        std::process::id(),
        solver.name(),
        problem.key()
    ));
    let output = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--toggle-collect={MEASURED}"))
        .arg("--collect-atstart=no")
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&exe)
        .args(["--callgrind-one", &solver.name(), &problem.key()])
        .args(["--steps", &steps.to_string()])
        .output()
        .map_err(|e| format!("cannot run valgrind: {e}"))?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(5).collect();
        return Err(format!(
            "valgrind on {} {} failed ({}): {}",
            solver.name(),
            problem.key(),
            output.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        ));
    }
    let total = read_total(&out);
    let _ = std::fs::remove_file(&out);
    Ok(total? as f64 / steps as f64)
}

fn read_total(path: &Path) -> Result<u64, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    total_instructions(&text)
        .ok_or_else(|| format!("{}: no `summary:` or `totals:` line", path.display()))
}

/// The instruction total (the first event, Ir) of a callgrind output file.
pub fn total_instructions(text: &str) -> Option<u64> {
    let line = text
        .lines()
        .find(|l| l.starts_with("summary:"))
        .or_else(|| text.lines().find(|l| l.starts_with("totals:")))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::total_instructions;

    #[test]
    fn reads_the_summary_or_totals_line() {
        let text = "events: Ir\nfn=foo\n3 10\nsummary: 4567\n";
        assert_eq!(total_instructions(text), Some(4567));
        assert_eq!(total_instructions("events: Ir\ntotals: 89\n"), Some(89));
        assert_eq!(total_instructions("events: Ir\n"), None);
    }
}
