//! The reference solver as a bench row: `ReferenceSolver::solve` (run-time
//! sizes, nalgebra; the spec's K iterations, warm-started).

use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::{Params, Problem};

use super::StepSolver;
use crate::instances::Instance;

#[derive(Default)]
pub struct Reference {
    solver: Option<ReferenceSolver>,
    params: Vec<Params>,
}

impl StepSolver for Reference {
    fn prepare(&mut self, problem: &Problem, instances: &[Instance]) -> Result<(), String> {
        self.solver = Some(ReferenceSolver::new(problem));
        self.params = instances.iter().map(|i| i.params.clone()).collect();
        Ok(())
    }

    fn reset(&mut self) {
        if let Some(solver) = &mut self.solver {
            solver.reset();
        }
    }

    fn step(&mut self, index: usize) {
        if let Some(solver) = &mut self.solver {
            let status = solver.solve(&self.params[index]);
            std::hint::black_box(status);
        }
    }

    fn z(&self) -> Vec<f64> {
        self.solver
            .as_ref()
            .map_or_else(Vec::new, |s| s.z().as_slice().to_vec())
    }
}
