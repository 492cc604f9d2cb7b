//! The reference solver as a bench row: `ReferenceSolver::solve` (run-time
//! sizes, nalgebra; the spec's K iterations, warm-started), or
//! `ReferenceSolver::solve_with` at another K.

use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::{Params, Problem};

use super::StepSolver;
use crate::instances::Instance;

pub struct Reference {
    iterations: Option<usize>,
    solver: Option<ReferenceSolver>,
    params: Vec<Params>,
}

impl Reference {
    /// At the spec's iterations, or at `iterations`.
    pub fn new(iterations: Option<usize>) -> Reference {
        Reference {
            iterations,
            solver: None,
            params: Vec::new(),
        }
    }
}

impl StepSolver for Reference {
    fn clear(&mut self) {
        self.solver = None;
        self.params.clear();
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        if self.solver.is_none() {
            self.solver = Some(ReferenceSolver::new(problem));
        }
        self.params.push(instance.params.clone());
        Ok(self.params.len() - 1)
    }

    fn reset(&mut self) {
        if let Some(solver) = &mut self.solver {
            solver.reset();
        }
    }

    fn step(&mut self, index: usize) {
        if let Some(solver) = &mut self.solver {
            let params = &self.params[index];
            let status = match self.iterations {
                None => solver.solve(params),
                Some(k) => {
                    let kappa = solver.settings().kappa;
                    solver.solve_with(params, k, kappa)
                }
            };
            std::hint::black_box(status);
        }
    }

    fn z(&self) -> Vec<f64> {
        self.solver
            .as_ref()
            .map_or_else(Vec::new, |s| s.z().as_slice().to_vec())
    }
}
