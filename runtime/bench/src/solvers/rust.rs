//! The generated Rust modules as bench rows: `Solver::solve` (the spec's K
//! Newton iterations, warm-started from the previous step's solution), or
//! `Solver::solve_with_iterations` for another K given at run time.

use fastmpc_codegen::Problem;

use super::StepSolver;
use crate::instances::Instance;
use crate::problems::ProblemId;

/// The generated Rust solver of `problem`, at the spec's iterations or at
/// `iterations` (at most the module's `MAX_ITERATIONS`).
pub fn solver(problem: ProblemId, iterations: Option<usize>) -> Box<dyn StepSolver> {
    match problem {
        ProblemId::AxisT10 => Box::new(axis_t10::Bench::new(iterations)),
        ProblemId::AxisT20 => Box::new(axis_t20::Bench::new(iterations)),
        ProblemId::AxisT30 => Box::new(axis_t30::Bench::new(iterations)),
        ProblemId::AxisT60 => Box::new(axis_t60::Bench::new(iterations)),
        ProblemId::Planar => Box::new(planar::Bench::new(iterations)),
        ProblemId::Masses => Box::new(masses::Bench::new(iterations)),
        ProblemId::CrazyflieT10 => Box::new(crazyflie_t10::Bench::new(iterations)),
        ProblemId::CrazyflieT20 => Box::new(crazyflie_t20::Bench::new(iterations)),
    }
}

/// A generated module's `Params` for one instance.
pub trait FromParams: Sized {
    fn from_params(problem: &Problem, params: &fastmpc_codegen::Params) -> Self;
}

/// The bench row of one generated module; with `polytopes`, its `Params`
/// has the planar model's polytope fields.
macro_rules! generated_rust {
    ($name:ident, $module:path $(, $polytopes:ident)?) => {
        pub mod $name {
            use $module as generated;

            use super::{FromParams, Instance, Problem, StepSolver};

            impl FromParams for generated::Params {
                fn from_params(_problem: &Problem, p: &fastmpc_codegen::Params) -> Self {
                    let mut g = generated::Params::zeroed();
                    g.x0.copy_from_slice(p.x0.as_slice());
                    g.w.copy_from_slice(p.w.as_slice());
                    g.target.copy_from_slice(p.target.as_slice());
                    for (field, value) in g.bounds_mut().into_iter().zip(&p.bounds) {
                        *field = *value;
                    }
                    $(generated_rust!(@$polytopes g, _problem, p);)?
                    g
                }
            }

            pub struct Bench {
                solver: Box<generated::Solver>,
                iterations: Option<usize>,
                params: Vec<generated::Params>,
            }

            impl Bench {
                pub fn new(iterations: Option<usize>) -> Bench {
                    Bench {
                        solver: Box::new(generated::Solver::new()),
                        iterations,
                        params: Vec::new(),
                    }
                }
            }

            impl StepSolver for Bench {
                fn clear(&mut self) {
                    self.params.clear();
                    self.solver.reset();
                }

                fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
                    self.params.push(generated::Params::from_params(problem, &instance.params));
                    Ok(self.params.len() - 1)
                }

                fn reset(&mut self) {
                    self.solver.reset();
                }

                fn step(&mut self, index: usize) {
                    let params = &self.params[index];
                    let status = match self.iterations {
                        None => self.solver.solve(params),
                        Some(k) => self.solver.solve_with_iterations(params, k),
                    };
                    std::hint::black_box(status);
                }

                fn z(&self) -> Vec<f64> {
                    let (x, du) = (self.solver.states(), self.solver.inputs());
                    let mut z = Vec::with_capacity(generated::HORIZON * (generated::NX + generated::NU));
                    for k in 0..generated::HORIZON {
                        z.extend_from_slice(&du[k]);
                        z.extend_from_slice(&x[k]);
                    }
                    z
                }
            }
        }
    };
    (@polytopes $g:ident, $problem:ident, $p:ident) => {
        let group = &$problem.polytopes[0];
        for (k, stage) in $p.polytopes[0].iter().enumerate() {
            for r in 0..group.rows {
                for c in 0..group.states.len() {
                    $g.polytope0_a[k][r][c] = stage.a[(r, c)];
                }
                $g.polytope0_b[k][r] = stage.b[r];
            }
        }
    };
}

generated_rust!(axis_t10, crate::generated::ardrone_axis_t10);
generated_rust!(axis_t20, fastmpc_generated::ardrone_axis);
generated_rust!(axis_t30, crate::generated::ardrone_axis_t30);
generated_rust!(axis_t60, crate::generated::ardrone_axis_t60);
generated_rust!(planar, fastmpc_generated::ardrone_planar, polytopes);
generated_rust!(masses, fastmpc_generated::masses);
generated_rust!(crazyflie_t10, fastmpc_generated::crazyflie);
generated_rust!(crazyflie_t20, fastmpc_generated::crazyflie_t20);

/// `FLOPS_PER_SOLVE` of `problem`'s generated module (the flops the solver
/// description counts for one solve with the spec's iterations).
pub fn flops_per_solve(problem: ProblemId) -> usize {
    use crate::generated as bench;
    match problem {
        ProblemId::AxisT10 => bench::ardrone_axis_t10::FLOPS_PER_SOLVE,
        ProblemId::AxisT20 => fastmpc_generated::ardrone_axis::FLOPS_PER_SOLVE,
        ProblemId::AxisT30 => bench::ardrone_axis_t30::FLOPS_PER_SOLVE,
        ProblemId::AxisT60 => bench::ardrone_axis_t60::FLOPS_PER_SOLVE,
        ProblemId::Planar => fastmpc_generated::ardrone_planar::FLOPS_PER_SOLVE,
        ProblemId::Masses => fastmpc_generated::masses::FLOPS_PER_SOLVE,
        ProblemId::CrazyflieT10 => fastmpc_generated::crazyflie::FLOPS_PER_SOLVE,
        ProblemId::CrazyflieT20 => fastmpc_generated::crazyflie_t20::FLOPS_PER_SOLVE,
    }
}
