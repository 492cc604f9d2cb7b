//! Clarabel 0.11 on the exported flat QP, two rows:
//!
//! - `clarabel+setup`: every step builds a new `DefaultSolver` (its setup:
//!   equilibration, KKT assembly, symbolic factorisation) and solves;
//! - `clarabel` ("solve-only"): one solver is set up on the first instance;
//!   every step overwrites its P, q, A and b in place (`update_data`, same
//!   sparsity pattern) and solves. Clarabel has no warm start: each solve
//!   starts from its own initial point; only the setup is saved.
//!
//! Both use Clarabel's default tolerances with presolve off (data updates
//! need it off, and the QP has no infinite bound for it to remove: those are
//! left out by the conversion). Forming the flat QP from the parameters and
//! converting it into Clarabel's cones ([`ClarabelQp`], in fastmpc-codegen's
//! `clarabel_qp`) is not timed.
//!
//! The closed-loop table's "exact MPC" is the solve-only row at tight
//! tolerances ([`ClarabelBench::exact`]).

use fastmpc_codegen::Problem;
use fastmpc_codegen::instance::clarabel_qp::clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver,
};
use fastmpc_codegen::instance::clarabel_qp::{ClarabelQp, SolverStatus};

use super::StepSolver;
use crate::instances::Instance;

/// Clarabel's defaults, quiet, presolve off (see the module doc).
pub fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .expect("valid Clarabel settings")
}

/// "Exact": gap and feasibility to 1e-10 (the golden tests' settings), at
/// most 500 iterations, presolve off.
pub fn exact_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(500)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("valid Clarabel settings")
}

/// One of the Clarabel rows.
pub struct ClarabelBench {
    reuse_setup: bool,
    settings: fn() -> DefaultSettings<f64>,
    qps: Vec<ClarabelQp>,
    solver: Option<DefaultSolver<f64>>,
    x: Vec<f64>,
    /// Steps whose solve did not end `Solved`.
    failed: usize,
}

impl ClarabelBench {
    /// A new solver every step.
    pub fn with_setup() -> ClarabelBench {
        ClarabelBench {
            reuse_setup: false,
            settings,
            qps: Vec::new(),
            solver: None,
            x: Vec::new(),
            failed: 0,
        }
    }

    /// One solver, its data updated every step.
    pub fn solve_only() -> ClarabelBench {
        ClarabelBench {
            reuse_setup: true,
            ..ClarabelBench::with_setup()
        }
    }

    /// [`ClarabelBench::solve_only`] at [`exact_settings`].
    pub fn exact() -> ClarabelBench {
        ClarabelBench {
            settings: exact_settings,
            ..ClarabelBench::solve_only()
        }
    }
}

impl StepSolver for ClarabelBench {
    fn clear(&mut self) {
        self.qps.clear();
        self.solver = None;
        self.failed = 0;
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        let qp = ClarabelQp::new(&instance.flat);
        match self.qps.first() {
            None => {
                self.solver = Some(qp.setup((self.settings)())?);
                self.x = vec![0.0; problem.nz()];
            }
            Some(first) if !first.same_structure(&qp) => {
                return Err(format!(
                    "{}: the flat QP of step {} has another structure than step 0's",
                    problem.name,
                    self.qps.len()
                ));
            }
            Some(_) => {}
        }
        self.qps.push(qp);
        Ok(self.qps.len() - 1)
    }

    fn reset(&mut self) {}

    fn step(&mut self, index: usize) {
        // Every instance has step 0's structure (checked in push), on
        // which setup succeeded: neither call below can fail.
        let qp = &self.qps[index];
        if !self.reuse_setup {
            self.solver = Some(qp.setup((self.settings)()).expect("set up as step 0 was"));
        }
        let solver = self.solver.as_mut().expect("set up on the first push");
        if self.reuse_setup {
            solver
                .update_data(&qp.p.nzval, &qp.q, &qp.a.nzval, &qp.b)
                .expect("presolve is off and the pattern is step 0's");
        }
        solver.solve();
        if solver.solution.status != SolverStatus::Solved {
            self.failed += 1;
        }
        let n = self.x.len();
        self.x.copy_from_slice(&solver.solution.x[..n]);
    }

    fn z(&self) -> Vec<f64> {
        self.x.clone()
    }

    fn failed_steps(&self) -> usize {
        self.failed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instances::closed_loop;
    use crate::problems::ProblemId;

    /// Clarabel on the converted QP finds the barrier method's solution with
    /// kappa driven to 1e-8 (the reference solver's continuation), on
    /// instances of every bench family, and the update path (one set-up
    /// solver, new values) gives what a fresh setup gives.
    #[test]
    fn converted_qp_solves_to_the_continuation_solution() {
        for id in [ProblemId::AxisT10, ProblemId::Planar, ProblemId::Masses] {
            let problem = id.load().expect("the bench spec");
            let instances = closed_loop(id, &problem, 12);
            let mut solve_only = ClarabelBench::solve_only();
            solve_only.prepare(&problem, &instances).expect("prepares");
            for index in [3, 11] {
                let converged =
                    fastmpc_codegen::reference::converge(&problem, &instances[index].params, 1e-8);
                assert!(
                    converged.converged,
                    "{}: the continuation settles",
                    id.key()
                );
                let z = converged.solver.z();
                let scale = z.iter().fold(1.0f64, |m, x| m.max(x.abs()));

                let mut fresh = ClarabelBench::with_setup();
                fresh.prepare(&problem, &instances).expect("prepares");
                fresh.step(index);
                solve_only.step(index);
                for (what, x) in [("setup", fresh.z()), ("solve-only", solve_only.z())] {
                    let diff = x
                        .iter()
                        .zip(z.iter())
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    assert!(
                        diff <= 1e-5 * scale,
                        "{} step {index} ({what}): Clarabel differs from the continuation by {diff:.2e}",
                        id.key()
                    );
                }
            }
        }
    }
}
