//! Closed-loop quality: each solver closes its own loop on a problem's
//! [`Scenario`] (the same plant, initial state and disturbance sequence for
//! all), and what its plant did is scored:
//!
//! - the closed-loop cost, the spec's stage cost on the plant,
//!   `sum_k (x(k+1) - xS)' Q (x(k+1) - xS) + du(k)' R du(k)` plus the soft
//!   rows' penalties `rho1 s + rho2 s^2` on the plant's own excess, with `xS`
//!   the target exact knowledge of the disturbance's mean gives (eq. 10), and
//!   reported over the cost of exact MPC: Clarabel at tight tolerances
//!   ([`ClarabelBench::exact`]) closing the loop;
//! - the largest violation of the hard bounds by the plant: those on the
//!   applied input (or its rate) and those on the other states, each
//!   against the rows the controller was handed at that step;
//! - the time per step, the median over the loop (its cold first step not
//!   counted); the loops are advanced side by side, one step of each in a
//!   rotating order, so a busy machine slows them alike.
//!
//! Wang and Boyd's claim (Fast MPC with K = 5 Newton iterations gives
//! nearly the exact closed-loop cost) is measured with the generated Rust
//! solver at K = 2..10 iterations per step; the reference solver at the same
//! K closes the same loops, checked to the bit on the plant's states.

use std::time::Instant;

use fastmpc_codegen::Problem;
use nalgebra::DVector;

use crate::instances::{Instance, LoopState, Scenario, is_remembered_input};
use crate::problems::ProblemId;
use crate::solvers::clarabel::ClarabelBench;
use crate::solvers::{SolverId, StepSolver, reference, rust};
use crate::timing::median;

/// The iteration counts of the K sweep.
pub const SWEEP: std::ops::RangeInclusive<usize> = 2..=10;

/// What one controller's plant did over its loop.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The closed-loop cost (see the module doc).
    pub cost: f64,
    /// The soft rows' penalties in it.
    pub penalty: f64,
    /// Largest excess over the hard bounds on the applied input (or its
    /// rate); `None` when the model has none.
    pub input_violation: Option<f64>,
    /// The same over the hard bounds on the other states.
    pub state_violation: Option<f64>,
    /// Seconds of every step but the first.
    pub seconds: Vec<f64>,
    /// Steps whose solver reported missing its own stopping rule.
    pub failed_steps: usize,
    /// The plant's state after every step.
    pub states: Vec<DVector<f64>>,
}

impl Outcome {
    pub fn median_us(&self) -> f64 {
        median(&self.seconds) * 1e6
    }
}

/// One loop in progress.
struct Running {
    solver: Box<dyn StepSolver>,
    state: LoopState,
    outcome: Outcome,
}

/// Close one loop per solver on `scenario`, side by side.
pub fn close_loops(
    problem: &Problem,
    scenario: &Scenario,
    solvers: Vec<Box<dyn StepSolver>>,
) -> Result<Vec<Outcome>, String> {
    let kinds = BoundKinds::of(problem);
    let mut loops: Vec<Running> = solvers
        .into_iter()
        .map(|mut solver| {
            solver.clear();
            Running {
                solver,
                state: scenario.start(),
                outcome: Outcome {
                    cost: 0.0,
                    penalty: 0.0,
                    input_violation: kinds.input.then_some(0.0),
                    state_violation: kinds.state.then_some(0.0),
                    seconds: Vec::new(),
                    failed_steps: 0,
                    states: Vec::new(),
                },
            }
        })
        .collect();
    let n = loops.len();
    for step in 0..scenario.steps() {
        let target = scenario.exact_target(problem, step);
        for turn in 0..n {
            let running = &mut loops[(turn + step) % n];
            let instance = scenario.instance(problem, step, &running.state);
            let index = running.solver.push(problem, &instance)?;
            let start = Instant::now();
            running.solver.step(index);
            let seconds = start.elapsed().as_secs_f64();
            if step > 0 {
                running.outcome.seconds.push(seconds);
            }
            let du = running.solver.z()[..problem.nu()].to_vec();
            scenario.advance(problem, step, &mut running.state, &du);
            score(
                problem,
                &instance,
                &target,
                &du,
                &running.state.x,
                &mut running.outcome,
            );
        }
    }
    Ok(loops
        .into_iter()
        .map(|mut r| {
            r.outcome.failed_steps = r.solver.failed_steps();
            r.outcome
        })
        .collect())
}

/// Which kinds of hard bound a problem has.
struct BoundKinds {
    input: bool,
    state: bool,
}

impl BoundKinds {
    fn of(problem: &Problem) -> BoundKinds {
        let params = fastmpc_codegen::Params::zeros(problem);
        let qp = fastmpc_codegen::StructuredQp::new(problem, &params);
        let mut kinds = BoundKinds {
            input: false,
            state: false,
        };
        for row in plant_rows(problem, &qp).filter(|r| r.soft.is_none()) {
            match row.on {
                On::Input | On::RememberedInput => kinds.input = true,
                On::State => kinds.state = true,
            }
        }
        kinds
    }
}

/// What a row of the plant's constraints acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum On {
    /// The decision du(k) (the input, or its rate in input-rate form).
    Input,
    /// Remembered inputs only (the applied input of the input-rate form).
    RememberedInput,
    State,
}

/// One row over the plant's (du(k), x(k+1)): `a'v <= rhs`.
struct PlantRow<'a> {
    on: On,
    /// Over du(k) for [`On::Input`], over x(k+1) otherwise.
    a: &'a [f64],
    rhs: f64,
    soft: Option<fastmpc_codegen::spec::problem::Softness>,
}

/// The rows the controller was handed, as the plant meets them: stage 0's
/// on du(0) hold the applied du(k); stage 1's on x(1) hold the state the
/// plant reaches, x(k+1) (stage 1's rows on du(1) repeat stage 0's).
fn plant_rows<'a>(
    problem: &'a Problem,
    qp: &'a fastmpc_codegen::StructuredQp,
) -> impl Iterator<Item = PlantRow<'a>> + 'a {
    let nx = problem.nx();
    let inputs = qp.stages[0].rows.iter().map(|row| PlantRow {
        on: On::Input,
        a: row.a.as_slice(),
        rhs: row.rhs,
        soft: row.soft,
    });
    let states = qp.stages[1]
        .rows
        .iter()
        .filter(move |row| row.a.as_slice()[nx..].iter().all(|c| *c == 0.0))
        .map(move |row| {
            let a = &row.a.as_slice()[..nx];
            let remembered = a
                .iter()
                .enumerate()
                .all(|(i, c)| *c == 0.0 || is_remembered_input(problem, i));
            PlantRow {
                on: if remembered {
                    On::RememberedInput
                } else {
                    On::State
                },
                a,
                rhs: row.rhs,
                soft: row.soft,
            }
        });
    inputs.chain(states)
}

/// Add one step of the plant to `outcome`.
fn score(
    problem: &Problem,
    instance: &Instance,
    target: &DVector<f64>,
    du: &[f64],
    x_next: &DVector<f64>,
    outcome: &mut Outcome,
) {
    let e = x_next - target;
    let du_v = DVector::from_column_slice(du);
    let cost = (e.transpose() * &problem.q * &e)[0] + (du_v.transpose() * &problem.r * &du_v)[0];
    let mut penalty = 0.0;
    for row in plant_rows(problem, &instance.structured) {
        let v = if row.on == On::Input {
            du
        } else {
            x_next.as_slice()
        };
        let lhs: f64 = row.a.iter().zip(v).map(|(a, v)| a * v).sum();
        let excess = (lhs - row.rhs).max(0.0);
        let excess = if excess.is_nan() {
            f64::INFINITY
        } else {
            excess
        };
        match row.soft {
            Some(soft) => penalty += soft.rho1 * excess + soft.rho2 * excess * excess,
            None => {
                let worst = match row.on {
                    On::Input | On::RememberedInput => &mut outcome.input_violation,
                    On::State => &mut outcome.state_violation,
                };
                if let Some(w) = worst {
                    *w = w.max(excess);
                }
            }
        }
    }
    let finite = |x: f64| if x.is_nan() { f64::INFINITY } else { x };
    outcome.cost += finite(cost + penalty);
    outcome.penalty += finite(penalty);
    outcome.states.push(x_next.clone());
}

/// Every loop of one problem: exact MPC, the table's solvers, and the K
/// sweep.
pub struct ProblemLoops {
    pub exact: Outcome,
    /// The table's rows, in the order given.
    pub table: Vec<(SolverId, Outcome)>,
    /// The generated Rust at each K of [`SWEEP`].
    pub sweep: Vec<(usize, Outcome)>,
    /// Largest difference between the reference's and the generated
    /// solver's plant states over every K (`None`: not checked).
    pub reference_difference: Option<f64>,
}

/// Close, side by side on `scenario`: exact MPC, `table` (each with its
/// solver), the generated solver at every K of [`SWEEP`], and with
/// `check_reference` the reference at the same K.
pub fn run_problem(
    id: ProblemId,
    problem: &Problem,
    scenario: &Scenario,
    table: Vec<(SolverId, Box<dyn StepSolver>)>,
    check_reference: bool,
) -> Result<ProblemLoops, String> {
    let (ids, mut solvers): (Vec<SolverId>, Vec<Box<dyn StepSolver>>) = table.into_iter().unzip();
    solvers.insert(0, Box::new(ClarabelBench::exact()));
    for k in SWEEP {
        solvers.push(rust::solver(id, Some(k))?);
        if check_reference {
            solvers.push(Box::new(reference::Reference::new(Some(k))));
        }
    }
    let mut outcomes = close_loops(problem, scenario, solvers)?.into_iter();
    let mut next = || outcomes.next().ok_or("a loop is missing");
    let exact = next()?;
    let mut table = Vec::new();
    for id in ids {
        table.push((id, next()?));
    }
    let mut sweep = Vec::new();
    let mut difference: f64 = 0.0;
    for k in SWEEP {
        let generated = next()?;
        if check_reference {
            let reference = next()?;
            for (a, b) in generated.states.iter().zip(&reference.states) {
                let d = (a - b).amax();
                difference = difference.max(if d.is_nan() { f64::INFINITY } else { d });
            }
        }
        sweep.push((k, generated));
    }
    Ok(ProblemLoops {
        exact,
        table,
        sweep,
        reference_difference: check_reference.then_some(difference),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solvers::make;

    /// Exact MPC's loop is scored as a hand computation with the spec's
    /// numbers scores it; the generated Rust at the spec's K closes the same
    /// loop as `SolverId::GeneratedRust`, and the reference at K = 3 the
    /// same loop as the generated Rust at K = 3, to the bit.
    #[test]
    fn loops_are_scored_as_by_hand_and_the_reference_closes_the_same_loop() {
        let id = ProblemId::AxisT20;
        let problem = id.load().expect("the axis spec");
        let scenario = Scenario::new(id, &problem, 200);
        let solvers = vec![
            make(SolverId::GeneratedRust, id).expect("generated"),
            rust::solver(id, Some(problem.settings.iterations)).expect("generated"),
            rust::solver(id, Some(3)).expect("generated"),
            Box::new(reference::Reference::new(Some(3))),
            Box::new(ClarabelBench::exact()) as Box<dyn StepSolver>,
        ];
        let outcomes = close_loops(&problem, &scenario, solvers).expect("closes");
        assert_eq!(outcomes[0].states, outcomes[1].states);
        assert_eq!(outcomes[2].states, outcomes[3].states);
        assert_ne!(outcomes[1].states, outcomes[2].states);
        let exact = &outcomes[4];
        assert_eq!(exact.failed_steps, 0);

        // The cost by hand, with the axis spec's numbers: replay exact MPC's
        // inputs (du = the change of the applied input u, state 3) from its
        // plant's states; |v| <= 0.5 and the band on p are soft with
        // rho1 = 100, rho2 = 1000, |u| <= 0.37 is hard.
        let penalty = |excess: f64| {
            let s = excess.max(0.0);
            100.0 * s + 1000.0 * s * s
        };
        let mut state = scenario.start();
        let (mut cost, mut penalties) = (0.0, 0.0);
        for (step, x) in exact.states.iter().enumerate() {
            let band = scenario.instance(&problem, step, &state).params.bounds;
            let du = DVector::from_element(1, x[3] - state.x[3]);
            scenario.advance(&problem, step, &mut state, du.as_slice());
            assert!((&state.x - x).amax() < 1e-12, "step {step}");
            let e = x - scenario.exact_target(&problem, step);
            cost += (e.transpose() * &problem.q * &e)[0] + (du.transpose() * &problem.r * &du)[0];
            penalties +=
                penalty(x[1].abs() - 0.5) + penalty(band[0] - x[0]) + penalty(x[0] - band[1]);
            assert!(x[3].abs() <= 0.37 + 1e-9, "step {step}: u = {}", x[3]);
        }
        assert!(
            exact.input_violation.is_some_and(|v| v < 1e-8),
            "{:?}",
            exact.input_violation
        );
        assert_eq!(exact.state_violation, None);
        assert!(penalties > 0.0, "the loop meets its soft rows");
        assert!(
            (penalties - exact.penalty).abs() <= 1e-9 * penalties,
            "{penalties} vs {}",
            exact.penalty
        );
        cost += penalties;
        assert!(
            (cost - exact.cost).abs() <= 1e-9 * cost,
            "{cost} vs {}",
            exact.cost
        );
    }
}
