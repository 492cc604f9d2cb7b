//! tinympc-rs 0.2 (ADMM on a cached infinite-horizon Riccati solution) on
//! the axis model, what a Rust user would pick instead.
//!
//! Set up as close to the axis QP as it can express:
//! - the same discrete model (input-rate form: the state holds the applied
//!   input, the decision is its change), `HX = T + 1` state columns
//!   x(0)..x(T) and `HU = T` decisions du(0)..du(T-1);
//! - the weights are the Hessian of our cost, Q = 2 q and R = 2 r, and the
//!   reference is the target state xS at every stage (du's reference 0);
//! - the same boxes, hard here, at every stage x(1)..x(T): the soft |v| <= 0.5
//!   and the run-time band on p, and the hard |u| <= 0.37;
//! - [`RHO`] as the ADMM penalty (its examples use 2 and 8; the bench's
//!   sweep picked 10) with a fixed policy, its Riccati recursion
//!   iterated [`RICCATI_ITERATIONS`] times when set up (not timed).
//!
//! What it cannot express: the terminal equality v(T) = 0 and the terminal
//! weight (it uses its own Riccati cost), soft constraints, and the
//! disturbance estimate w (its model has no affine term). Its constraint
//! violation is measured on its own predicted trajectory against the
//! problem's rows, like every other row's.
//!
//! Two rows: at its defaults (at most 50 iterations, tolerances 1e-2 checked
//! every 5), and at exactly 500 iterations (tolerances 0, so it never stops
//! early). Its duals and slacks are shifted by one stage between steps (its
//! own warm start).

use fastmpc_codegen::Problem;
use nalgebra_tinympc as na;
use tinympc_rs::policy::FixedPolicy;
use tinympc_rs::project::time::Ranged;
use tinympc_rs::{Constraint, ProjectMultiExt, ProjectSingleExt};

use super::StepSolver;
use crate::instances::Instance;
use crate::problems::{Family, ProblemId};

/// States and decisions of the axis model.
const NX: usize = 4;
const NU: usize = 1;
/// The ADMM penalty. Swept over 0.1, 0.3, 1, 3, 10, 30 on the T = 20
/// sequence: the violation of |u| <= 0.37 at the defaults falls from 0.54
/// (0.1) and 0.09 (1) to 0.026 (10) and 0.022 (30); 10 it is.
pub const RHO: f64 = 10.0;
/// Iterations of the Riccati recursion that caches the LQR solution.
const RICCATI_ITERATIONS: usize = 1000;

/// How many ADMM iterations a step runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Iterations {
    /// tinympc-rs's defaults.
    Default,
    /// Exactly this many.
    Fixed(usize),
}

/// The tinympc-rs row for `problem` (the axis model only).
pub fn solver(problem: ProblemId, iterations: Iterations) -> Result<Box<dyn StepSolver>, String> {
    Ok(match problem {
        ProblemId::AxisT10 => Box::new(Tiny::<11, 10>::new(iterations)),
        ProblemId::AxisT20 => Box::new(Tiny::<21, 20>::new(iterations)),
        ProblemId::AxisT30 => Box::new(Tiny::<31, 30>::new(iterations)),
        ProblemId::AxisT60 => Box::new(Tiny::<61, 60>::new(iterations)),
        other => {
            debug_assert_ne!(other.family(), Family::Axis);
            return Err("tinympc-rs runs on the axis model only (boxes, no polytopes)".into());
        }
    })
}

type Box4 = tinympc_rs::Box<f64, NX>;
type StateConstraint<const HX: usize> = Constraint<f64, Ranged<Box4>, NX, HX>;
type Mpc<const HX: usize, const HU: usize> =
    tinympc_rs::Solver<f64, FixedPolicy<f64, NX, NU>, NX, NU, HX, HU>;

/// One step's input in tinympc-rs's form.
struct TinyStep<const HX: usize> {
    x0: na::SVector<f64, NX>,
    reference: na::SMatrix<f64, NX, HX>,
    bounds: Box4,
}

/// The model and weights, in tinympc-rs's nalgebra.
struct TinyModel {
    a: na::SMatrix<f64, NX, NX>,
    b: na::SMatrix<f64, NX, NU>,
    q: na::SMatrix<f64, NX, NX>,
    r: na::SMatrix<f64, NU, NU>,
}

pub struct Tiny<const HX: usize, const HU: usize> {
    iterations: Iterations,
    model: Option<TinyModel>,
    mpc: Option<Mpc<HX, HU>>,
    constraints: [StateConstraint<HX>; 1],
    steps: Vec<TinyStep<HX>>,
    z: Vec<f64>,
}

impl<const HX: usize, const HU: usize> Tiny<HX, HU> {
    fn new(iterations: Iterations) -> Self {
        let unbounded = Box4 {
            lower: na::SVector::from_element(f64::NEG_INFINITY),
            upper: na::SVector::from_element(f64::INFINITY),
        };
        Tiny {
            iterations,
            model: None,
            mpc: None,
            constraints: [unbounded.time_ranged(1..HX).constraint_owned()],
            steps: Vec::new(),
            z: Vec::new(),
        }
    }

    /// A solver with its cached Riccati solution and our iteration setting.
    fn setup(&mut self) -> Result<(), String> {
        let Some(m) = &self.model else {
            return Ok(());
        };
        let policy = FixedPolicy::new(
            RHO,
            RICCATI_ITERATIONS,
            &m.a,
            &m.b,
            &m.q,
            &m.r,
            &na::SMatrix::zeros(),
        )
        .map_err(|e| format!("tinympc-rs policy: {e:?}"))?;
        let mut mpc = Mpc::<HX, HU>::new(m.a, m.b, policy);
        if let Iterations::Fixed(n) = self.iterations {
            mpc.config.max_iter = n;
            mpc.config.prim_tol = 0.0;
            mpc.config.dual_tol = 0.0;
        }
        self.mpc = Some(mpc);
        self.constraints[0].reset();
        Ok(())
    }
}

/// The per-state box `[lower, upper]` of stage 1's single-variable rows (the
/// same at every stage), or an error for rows a box cannot hold.
fn stage_box(instance: &Instance) -> Result<Box4, String> {
    let mut bounds = Box4 {
        lower: na::SVector::from_element(f64::NEG_INFINITY),
        upper: na::SVector::from_element(f64::INFINITY),
    };
    for row in &instance.structured.stages[1].rows {
        let terms: Vec<(usize, f64)> = row
            .a
            .iter()
            .enumerate()
            .filter(|(_, a)| **a != 0.0)
            .map(|(i, a)| (i, *a))
            .collect();
        match terms.as_slice() {
            [(i, c)] if *i < NX && *c > 0.0 => bounds.upper[*i] = bounds.upper[*i].min(row.rhs / c),
            [(i, c)] if *i < NX => bounds.lower[*i] = bounds.lower[*i].max(row.rhs / c),
            _ => return Err("tinympc-rs: a stage row is not a box on one state".into()),
        }
    }
    if !instance.structured.stages[0].rows.is_empty() {
        return Err("tinympc-rs: rows on du are not set up in the bench".into());
    }
    Ok(bounds)
}

impl<const HX: usize, const HU: usize> StepSolver for Tiny<HX, HU> {
    fn prepare(&mut self, problem: &Problem, instances: &[Instance]) -> Result<(), String> {
        if (problem.nx(), problem.nu(), problem.horizon) != (NX, NU, HU) || HX != HU + 1 {
            return Err(format!(
                "tinympc-rs bench: {} is not the axis model at T = {HU}",
                problem.name
            ));
        }
        self.model = Some(TinyModel {
            a: na::SMatrix::from_fn(|i, j| problem.model.a[(i, j)]),
            b: na::SMatrix::from_fn(|i, j| problem.model.b[(i, j)]),
            q: na::SMatrix::from_fn(|i, j| 2.0 * problem.q[(i, j)]),
            r: na::SMatrix::from_fn(|i, j| 2.0 * problem.r[(i, j)]),
        });
        self.steps = instances
            .iter()
            .map(|i| {
                Ok(TinyStep {
                    x0: na::SVector::from_fn(|r, _| i.params.x0[r]),
                    reference: na::SMatrix::from_fn(|r, _| i.params.target[r]),
                    bounds: stage_box(i)?,
                })
            })
            .collect::<Result<_, String>>()?;
        self.z = vec![0.0; problem.nz()];
        self.setup()
    }

    fn reset(&mut self) {
        if let Err(message) = self.setup() {
            eprintln!("warning: {message}");
        }
    }

    fn step(&mut self, index: usize) {
        let Some(mpc) = &mut self.mpc else {
            return;
        };
        let step = &self.steps[index];
        self.constraints[0].projector_mut().projector = step.bounds;
        let solution = mpc
            .initial_condition(step.x0)
            .x_reference(&step.reference)
            .x_constraints(&mut self.constraints[..])
            .solve();
        std::hint::black_box(solution.iterations);
        for k in 0..HU {
            let at = k * (NX + NU);
            self.z[at] = solution.u_prediction(k)[0];
            let x = solution.x_prediction(k + 1);
            self.z[at + NU..at + NU + NX].copy_from_slice(x.as_slice());
        }
    }

    fn z(&self) -> Vec<f64> {
        self.z.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instances::closed_loop;

    /// The boxes handed to tinympc-rs are the axis spec's: |v| <= 0.5,
    /// |u| <= 0.37, the run-time band on p, nothing on a.
    #[test]
    fn boxes_are_the_specs() {
        let id = ProblemId::AxisT20;
        let problem = id.load().expect("the axis spec");
        let instances = closed_loop(id, &problem, 3);
        for instance in &instances {
            let b = stage_box(instance).expect("the axis rows are boxes");
            let (lower_p, upper_p) = (instance.params.bounds[0], instance.params.bounds[1]);
            assert_eq!(
                b.lower.as_slice(),
                &[lower_p, -0.5, f64::NEG_INFINITY, -0.37]
            );
            assert_eq!(b.upper.as_slice(), &[upper_p, 0.5, f64::INFINITY, 0.37]);
        }
        assert!(solver(ProblemId::Planar, Iterations::Default).is_err());
    }
}
