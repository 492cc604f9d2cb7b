//! The generated Rust modules as bench rows: `Solver::solve` (the spec's K
//! Newton iterations, warm-started from the previous step's solution), or
//! `Solver::solve_with_iterations` for another K given at run time. The
//! shipped specs' factorisation variants (`<name>_schur`, `<name>_riccati`)
//! are rows of their own, and so are the shipped specs in single precision
//! (`fastmpc_generated::f32::<name>`).

use fastmpc_codegen::Problem;
use fastmpc_codegen::spec::problem::Factorization;

use super::{Real, StepSolver};
use crate::instances::Instance;
use crate::problems::ProblemId;

/// The generated Rust solver of `problem`, at the spec's iterations or at
/// `iterations` (at most the module's `MAX_ITERATIONS`).
pub fn solver(problem: ProblemId, iterations: Option<usize>) -> Box<dyn StepSolver> {
    (module(problem).boxed)(iterations)
}

/// The factorisation variant `f` of the shipped `problem` (at the spec's
/// iterations), or why the bench has none.
pub fn factored(problem: ProblemId, f: Factorization) -> Result<Box<dyn StepSolver>, String> {
    let module = variant_module(problem, f).ok_or_else(|| no_variant(problem, f))?;
    Ok((module.boxed)(None))
}

/// The single-precision solver of the shipped `problem`, or why the bench
/// has none.
pub fn single(problem: ProblemId) -> Result<Box<dyn StepSolver>, String> {
    let module = f32_module(problem).ok_or_else(|| no_f32(problem))?;
    Ok((module.boxed)(None))
}

/// Why there is no f32 row of `problem`.
pub fn no_f32(problem: ProblemId) -> String {
    format!(
        "no f32 solver of {} (the generated crate has the shipped specs in f32)",
        problem.key()
    )
}

/// The counted flops of the f32 solver of `problem`, if the bench has it.
pub fn f32_flops(problem: ProblemId) -> Option<Flops> {
    f32_module(problem).map(|m| m.flops)
}

/// Why there is no row of the factorisation variant `f` of `problem`.
pub fn no_variant(problem: ProblemId, f: Factorization) -> String {
    format!(
        "no `{}` variant of {} (the bench derives them for the shipped specs)",
        f.name(),
        problem.key()
    )
}

/// The counted flops of `problem`'s generated module (the spec as it is).
pub fn flops(problem: ProblemId) -> Flops {
    module(problem).flops
}

/// The counted flops of the variant `f` of `problem`, if the bench has it.
pub fn factored_flops(problem: ProblemId, f: Factorization) -> Option<Flops> {
    variant_module(problem, f).map(|m| m.flops)
}

/// One generated module as the bench uses it.
#[derive(Clone, Copy)]
pub struct Module {
    /// Its row, at the spec's iterations (`None`) or at `Some(K)`.
    boxed: fn(Option<usize>) -> Box<dyn StepSolver>,
    flops: Flops,
}

/// The flops the solver description counts (a generated module's
/// `FLOPS_PER_ITERATION` and `FLOPS_PER_SOLVE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flops {
    /// One Newton iteration (one line-search trial).
    pub iteration: usize,
    /// One solve with the spec's iterations.
    pub solve: usize,
}

/// The generated module of `problem`'s spec as it is.
fn module(problem: ProblemId) -> Module {
    match problem {
        ProblemId::AxisT10 => axis_t10::MODULE,
        ProblemId::AxisT20 => axis_t20::MODULE,
        ProblemId::AxisT30 => axis_t30::MODULE,
        ProblemId::AxisT60 => axis_t60::MODULE,
        ProblemId::Planar => planar::MODULE,
        ProblemId::Masses => masses::MODULE,
        ProblemId::CrazyflieT10 => crazyflie_t10::MODULE,
        ProblemId::CrazyflieT20 => crazyflie_t20::MODULE,
    }
}

/// The generated module of the variant `f` of the shipped `problem`.
fn variant_module(problem: ProblemId, f: Factorization) -> Option<Module> {
    use Factorization::{Riccati, Schur};
    Some(match (problem, f) {
        (ProblemId::AxisT20, Schur) => axis_t20_schur::MODULE,
        (ProblemId::AxisT20, Riccati) => axis_t20_riccati::MODULE,
        (ProblemId::Planar, Schur) => planar_schur::MODULE,
        (ProblemId::Planar, Riccati) => planar_riccati::MODULE,
        (ProblemId::Masses, Schur) => masses_schur::MODULE,
        (ProblemId::Masses, Riccati) => masses_riccati::MODULE,
        (ProblemId::CrazyflieT10, Schur) => crazyflie_t10_schur::MODULE,
        (ProblemId::CrazyflieT10, Riccati) => crazyflie_t10_riccati::MODULE,
        (ProblemId::CrazyflieT20, Schur) => crazyflie_t20_schur::MODULE,
        (ProblemId::CrazyflieT20, Riccati) => crazyflie_t20_riccati::MODULE,
        _ => return None,
    })
}

/// The single-precision module of the shipped `problem`.
fn f32_module(problem: ProblemId) -> Option<Module> {
    Some(match problem {
        ProblemId::AxisT20 => axis_t20_f32::MODULE,
        ProblemId::Planar => planar_f32::MODULE,
        ProblemId::Masses => masses_f32::MODULE,
        ProblemId::CrazyflieT10 => crazyflie_t10_f32::MODULE,
        ProblemId::CrazyflieT20 => crazyflie_t20_f32::MODULE,
        _ => return None,
    })
}

/// A generated module's `Params` for one instance.
pub trait FromParams: Sized {
    fn from_params(problem: &Problem, params: &fastmpc_codegen::Params) -> Self;
}

/// `to[i] = from[i]` in the solver's precision (rounded once).
fn convert<R: Real>(to: &mut [R], from: &[f64]) {
    for (to, from) in to.iter_mut().zip(from) {
        *to = R::from_f64(*from);
    }
}

/// The bench row of one generated module; with `polytopes`, its `Params`
/// has the planar model's polytope fields.
macro_rules! generated_rust {
    ($name:ident, $module:path $(, $polytopes:ident)?) => {
        pub mod $name {
            use $module as generated;

            use super::{FromParams, Instance, Problem, Real, StepSolver, convert};

            impl FromParams for generated::Params {
                fn from_params(_problem: &Problem, p: &fastmpc_codegen::Params) -> Self {
                    let mut g = generated::Params::zeroed();
                    convert(&mut g.x0, p.x0.as_slice());
                    convert(&mut g.w, p.w.as_slice());
                    convert(&mut g.target, p.target.as_slice());
                    for (field, value) in g.bounds_mut().into_iter().zip(&p.bounds) {
                        *field = Real::from_f64(*value);
                    }
                    $(generated_rust!(@$polytopes g, _problem, p);)?
                    g
                }
            }

            pub const MODULE: super::Module = super::Module {
                boxed: |iterations| Box::new(Bench::new(iterations)),
                flops: super::Flops {
                    iteration: generated::FLOPS_PER_ITERATION,
                    solve: generated::FLOPS_PER_SOLVE,
                },
            };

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
                        z.extend(du[k].iter().chain(&x[k]).map(|v| Real::to_f64(*v)));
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
                    $g.polytope0_a[k][r][c] = Real::from_f64(stage.a[(r, c)]);
                }
                $g.polytope0_b[k][r] = Real::from_f64(stage.b[r]);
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

generated_rust!(axis_t20_schur, crate::generated::ardrone_axis_schur);
generated_rust!(axis_t20_riccati, crate::generated::ardrone_axis_riccati);
generated_rust!(
    planar_schur,
    crate::generated::ardrone_planar_schur,
    polytopes
);
generated_rust!(
    planar_riccati,
    crate::generated::ardrone_planar_riccati,
    polytopes
);
generated_rust!(masses_schur, crate::generated::masses_schur);
generated_rust!(masses_riccati, crate::generated::masses_riccati);
generated_rust!(crazyflie_t10_schur, crate::generated::crazyflie_schur);
generated_rust!(crazyflie_t10_riccati, crate::generated::crazyflie_riccati);
generated_rust!(crazyflie_t20_schur, crate::generated::crazyflie_t20_schur);
generated_rust!(
    crazyflie_t20_riccati,
    crate::generated::crazyflie_t20_riccati
);

generated_rust!(axis_t20_f32, fastmpc_generated::f32::ardrone_axis);
generated_rust!(
    planar_f32,
    fastmpc_generated::f32::ardrone_planar,
    polytopes
);
generated_rust!(masses_f32, fastmpc_generated::f32::masses);
generated_rust!(crazyflie_t10_f32, fastmpc_generated::f32::crazyflie);
generated_rust!(crazyflie_t20_f32, fastmpc_generated::f32::crazyflie_t20);
