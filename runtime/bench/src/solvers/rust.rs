//! The generated Rust modules as bench rows: `Solver::solve` (the spec's K
//! Newton iterations, warm-started from the previous step's solution), or
//! `Solver::solve_with_iterations` for another K given at run time. The
//! shipped specs' factorisation variants (`<name>_schur`, `<name>_riccati`)
//! are rows of their own, and so are the shipped specs in single precision
//! (`fastmpc_generated::f32::<name>`).

use fastmpc_codegen::Problem;
use fastmpc_codegen::spec::problem::{Factorization, Precision};
use fastmpc_control::GeneratedSolver;

use super::StepSolver;
use crate::instances::Instance;
use crate::problems::ProblemId;

/// The generated Rust solver of `problem`, at the spec's iterations or at
/// `iterations` (at most the module's `MAX_ITERATIONS`).
pub fn solver(
    problem: ProblemId,
    iterations: Option<usize>,
) -> Result<Box<dyn StepSolver>, String> {
    Ok((module(problem)?.boxed)(iterations))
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
pub fn flops(problem: ProblemId) -> Option<Flops> {
    module(problem).ok().map(|m| m.flops)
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

/// `Module` of the adapter `$adapter` of the generated module `$m`.
macro_rules! module_of {
    ($adapter:ty, $($m:ident)::+) => {
        Module::of::<$adapter, { $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY }, { $($m)::+::HORIZON }>()
    };
}

/// The `Module` of the bench-only module `$name` (`crate::generated`).
macro_rules! bench_module {
    ($name:ident) => {
        module_of!(bench_only::$name::F64, crate::generated::$name)
    };
}

/// The generated module of `problem`'s spec as it is.
fn module(problem: ProblemId) -> Result<Module, String> {
    Ok(match problem {
        ProblemId::AxisT10 => bench_module!(ardrone_axis_t10),
        ProblemId::AxisT30 => bench_module!(ardrone_axis_t30),
        ProblemId::AxisT60 => bench_module!(ardrone_axis_t60),
        _ => shipped(problem, Precision::F64).ok_or_else(|| {
            format!(
                "no generated Rust of {} (not in fastmpc_generated::for_each_model!)",
                problem.key()
            )
        })?,
    })
}

/// The generated module of the variant `f` of the shipped `problem`.
fn variant_module(problem: ProblemId, f: Factorization) -> Option<Module> {
    use Factorization::{Riccati, Schur};
    Some(match (problem, f) {
        (ProblemId::AxisT20, Schur) => bench_module!(ardrone_axis_schur),
        (ProblemId::AxisT20, Riccati) => bench_module!(ardrone_axis_riccati),
        (ProblemId::Planar, Schur) => bench_module!(ardrone_planar_schur),
        (ProblemId::Planar, Riccati) => bench_module!(ardrone_planar_riccati),
        (ProblemId::Masses, Schur) => bench_module!(masses_schur),
        (ProblemId::Masses, Riccati) => bench_module!(masses_riccati),
        (ProblemId::CrazyflieT10, Schur) => bench_module!(crazyflie_schur),
        (ProblemId::CrazyflieT10, Riccati) => bench_module!(crazyflie_riccati),
        (ProblemId::CrazyflieT20, Schur) => bench_module!(crazyflie_t20_schur),
        (ProblemId::CrazyflieT20, Riccati) => bench_module!(crazyflie_t20_riccati),
        _ => return None,
    })
}

/// The single-precision module of the shipped `problem`.
fn f32_module(problem: ProblemId) -> Option<Module> {
    shipped(problem, Precision::F32)
}

/// The generated crate's module of the shipped `problem` in `precision`.
fn shipped(problem: ProblemId, precision: Precision) -> Option<Module> {
    problem
        .shipped_spec()
        .and_then(|name| shipped_module(name, precision))
}

/// `shipped_module`: every module of the generated crate the adapter takes,
/// by its spec's name, from the crate's own list.
macro_rules! shipped_modules {
    ($($name:ident { f64: $($f64:ident)::+, f32: $($f32:ident)::+, params: $kind:ident })*) => {
        /// The generated crate's module `name` in `precision` (`None`: no
        /// such module, or one of kind `other`, which the bench does not run).
        fn shipped_module(name: &str, precision: Precision) -> Option<Module> {
            $(
                if name == stringify!($name) {
                    return shipped_modules!(@row $kind, $name, precision, $($f64)::+);
                }
            )*
            None
        }
    };
    (@row other, $name:ident, $precision:ident, $($m:ident)::+) => {
        None
    };
    (@row $kind:ident, $name:ident, $precision:ident, $($m:ident)::+) => {
        Some(match $precision {
            Precision::F64 => module_of!(adapters::$name::F64, $($m)::+),
            Precision::F32 => module_of!(adapters::$name::F32, $($m)::+),
        })
    };
}
fastmpc_generated::for_each_model!(shipped_modules);

/// The adapters of the generated crate's modules (`name::F64`, `name::F32`).
mod adapters {
    fastmpc_generated::for_each_model!(fastmpc_control::generated_solvers);
}

/// The adapters of the bench's own modules (`runtime/bench/build.rs`), `name::F64`.
mod bench_only {
    macro_rules! adapt {
        ($($name:ident: $kind:ident),* $(,)?) => {
            $(pub mod $name {
                fastmpc_control::generated_solver!(
                    pub F64,
                    crate::generated::$name,
                    model: crate::generated::$name,
                    params: $kind
                );
            })*
        };
    }
    adapt!(
        ardrone_axis_t10: bounds,
        ardrone_axis_t30: bounds,
        ardrone_axis_t60: bounds,
        ardrone_axis_schur: bounds,
        ardrone_axis_riccati: bounds,
        ardrone_planar_schur: polytope,
        ardrone_planar_riccati: polytope,
        masses_schur: bounds,
        masses_riccati: bounds,
        crazyflie_schur: bounds,
        crazyflie_riccati: bounds,
        crazyflie_t20_schur: bounds,
        crazyflie_t20_riccati: bounds,
    );
}

impl Module {
    /// The row of the adapted module `S`.
    fn of<S, const NX: usize, const NU: usize, const NY: usize, const H: usize>() -> Module
    where
        S: GeneratedSolver<NX, NU, NY, H> + 'static,
    {
        Module {
            boxed: |iterations| Box::new(Bench::<S, NX, NU, NY, H>::new(iterations)),
            flops: Flops {
                iteration: S::FLOPS_PER_ITERATION,
                solve: S::FLOPS_PER_SOLVE,
            },
        }
    }
}

/// One generated module's bench row: its instances converted to its
/// `Params` up front (not timed), one solve per step.
struct Bench<
    S: GeneratedSolver<NX, NU, NY, H>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const H: usize,
> {
    solver: Box<S>,
    iterations: Option<usize>,
    params: Vec<S::Params>,
}

impl<S, const NX: usize, const NU: usize, const NY: usize, const H: usize> Bench<S, NX, NU, NY, H>
where
    S: GeneratedSolver<NX, NU, NY, H>,
{
    fn new(iterations: Option<usize>) -> Self {
        Bench {
            solver: Box::new(S::new()),
            iterations,
            params: Vec::new(),
        }
    }
}

/// `problem`'s instance `p` as the module's `Params` (in its precision).
fn params<S, const NX: usize, const NU: usize, const NY: usize, const H: usize>(
    problem: &Problem,
    p: &fastmpc_codegen::Params,
) -> Result<S::Params, String>
where
    S: GeneratedSolver<NX, NU, NY, H>,
{
    let size = |what: &str| format!("{}: {what} is not of the module's size", problem.name);
    let array = |v: &[f64], what: &str| <[f64; NX]>::try_from(v).map_err(|_| size(what));
    let mut g = S::params(
        &array(p.x0.as_slice(), "x0")?,
        &array(p.w.as_slice(), "w")?,
        &array(p.target.as_slice(), "target")?,
    );
    for (slot, value) in p.bounds.iter().enumerate() {
        if !S::set_bound(&mut g, slot, *value) {
            return Err(size("the run-time bounds"));
        }
    }
    for (group, stages) in problem.polytopes.iter().zip(&p.polytopes) {
        for (k, stage) in stages.iter().enumerate() {
            for r in 0..group.rows {
                let a: Vec<f64> = (0..group.states.len()).map(|c| stage.a[(r, c)]).collect();
                if !S::set_polytope_row(&mut g, k, r, &a, stage.b[r]) {
                    return Err(size("a polytope row"));
                }
            }
        }
    }
    Ok(g)
}

impl<S, const NX: usize, const NU: usize, const NY: usize, const H: usize> StepSolver
    for Bench<S, NX, NU, NY, H>
where
    S: GeneratedSolver<NX, NU, NY, H>,
{
    fn clear(&mut self) {
        self.params.clear();
        self.solver.reset();
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        self.params
            .push(params::<S, NX, NU, NY, H>(problem, &instance.params)?);
        Ok(self.params.len() - 1)
    }

    fn reset(&mut self) {
        self.solver.reset();
    }

    fn step(&mut self, index: usize) {
        let params = &self.params[index];
        let iterations = self.iterations.unwrap_or(S::ITERATIONS);
        std::hint::black_box(self.solver.solve(params, iterations));
    }

    fn z(&self) -> Vec<f64> {
        let (x, du) = (self.solver.states(), self.solver.inputs());
        let mut z = Vec::with_capacity(H * (NX + NU));
        for k in 0..H {
            z.extend(du[k].iter().chain(&x[k]));
        }
        z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instances::closed_loop;

    /// `z` of the module `$m` used directly, as the bench rows did before the
    /// shared adapter, on `problem`'s instances (warm-started, the spec's K).
    macro_rules! direct_z {
        ($m:path, $problem:expr, $instances:expr) => {{
            use $m as m;
            let mut solver = Box::new(m::Solver::new());
            let mut zs = Vec::new();
            for instance in $instances {
                let p = &instance.params;
                let mut g = m::Params::zeroed();
                let real = |v: &f64| <_ as fastmpc_codegen::describe::interp::Float>::from_f64(*v);
                g.x0 = std::array::from_fn(|i| real(&p.x0[i]));
                g.w = std::array::from_fn(|i| real(&p.w[i]));
                g.target = std::array::from_fn(|i| real(&p.target[i]));
                for (field, value) in g.bounds_mut().into_iter().zip(&p.bounds) {
                    *field = real(value);
                }
                direct_z!(@polytopes g, $problem, p, real);
                let _ = solver.solve(&g);
                let mut z = Vec::new();
                for k in 0..m::HORIZON {
                    let (du, x) = (solver.inputs()[k], solver.states()[k]);
                    z.extend(du.iter().chain(&x).map(|v| f64::from(*v)));
                }
                zs.push(z);
            }
            zs
        }};
        (@polytopes $g:ident, $problem:expr, $p:ident, $real:ident) => {
            if let Some(group) = $problem.polytopes.first() {
                for (k, stage) in $p.polytopes[0].iter().enumerate() {
                    for r in 0..group.rows {
                        for c in 0..group.states.len() {
                            $g.polytope0_a[k][r][c] = $real(&stage.a[(r, c)]);
                        }
                        $g.polytope0_b[k][r] = $real(&stage.b[r]);
                    }
                }
            }
        };
    }

    /// The rows through the adapter solve what the modules solve directly,
    /// to the bit, in f64 and f32 (the planar one with its polytope rows).
    #[test]
    fn adapted_rows_equal_the_modules_used_directly() {
        let problem = ProblemId::Planar.load().expect("the planar spec");
        let instances = closed_loop(ProblemId::Planar, &problem, 40);
        let adapted = |precision| {
            let mut row = (shipped(ProblemId::Planar, precision).expect("a row").boxed)(None);
            row.prepare(&problem, &instances).expect("converts");
            (0..instances.len())
                .map(|i| {
                    row.step(i);
                    row.z()
                })
                .collect::<Vec<_>>()
        };
        let f64_direct = direct_z!(fastmpc_generated::ardrone_planar, problem, &instances);
        let f32_direct = direct_z!(fastmpc_generated::f32::ardrone_planar, problem, &instances);
        assert_eq!(adapted(Precision::F64), f64_direct);
        assert_eq!(adapted(Precision::F32), f32_direct);
        assert_ne!(f64_direct, f32_direct);
    }
}
