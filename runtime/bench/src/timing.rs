//! The measurement: every solver replays the instance sequence in order,
//! interleaved with the others so that noise from a busy machine (2 cores,
//! other processes) falls on all of them alike.
//!
//! One round resets every solver and walks the sequence in blocks of
//! [`Plan::block`] consecutive steps: each solver runs the block (its own warm
//! start chain), then the next solver, in an order that rotates from block
//! to block. Each step is timed alone; the first step of a round (a cold
//! start) is not counted. A row's figure is the median over all its counted
//! steps of all rounds.

use std::time::Instant;

use fastmpc_codegen::Problem;

use super::instances::Instance;
use super::solvers::StepSolver;
use super::violation::{Violation, violation};

/// How long to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    /// Passes over the sequence.
    pub rounds: usize,
    /// Consecutive steps one solver runs before the next takes over.
    pub block: usize,
}

/// One solver's measurements on one problem.
#[derive(Debug, Clone, Default)]
pub struct Measured {
    /// Seconds of every counted step.
    pub seconds: Vec<f64>,
    /// The largest violation over the steps of the first round.
    pub violation: Violation,
}

impl Measured {
    /// The median step time in microseconds.
    pub fn median_us(&self) -> f64 {
        median(&self.seconds) * 1e6
    }
}

/// The median of `values` (NaN when empty).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mid = sorted.len() / 2;
    if sorted.len() % 2 == 1 {
        sorted[mid]
    } else {
        0.5 * (sorted[mid - 1] + sorted[mid])
    }
}

/// Measure `solvers` (already prepared) on `instances` of `problem`.
pub fn measure(
    problem: &Problem,
    instances: &[Instance],
    solvers: &mut [Box<dyn StepSolver>],
    plan: Plan,
) -> Vec<Measured> {
    let mut measured = vec![Measured::default(); solvers.len()];
    let block = plan.block.max(1);
    let blocks = instances.len().div_ceil(block);
    for round in 0..plan.rounds {
        for solver in solvers.iter_mut() {
            solver.reset();
        }
        for b in 0..blocks {
            let steps = b * block..((b + 1) * block).min(instances.len());
            for turn in 0..solvers.len() {
                let which = (turn + b + round) % solvers.len();
                let solver = &mut solvers[which];
                for index in steps.clone() {
                    let start = Instant::now();
                    solver.step(index);
                    let seconds = start.elapsed().as_secs_f64();
                    if index > 0 {
                        measured[which].seconds.push(seconds);
                    }
                    if round == 0 {
                        let v = violation(problem, &instances[index].structured, &solver.z());
                        measured[which].violation = measured[which].violation.max(v);
                    }
                }
            }
        }
    }
    measured
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}
