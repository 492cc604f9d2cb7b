//! tinympc-rs 0.2 (ADMM on a cached infinite-horizon Riccati solution) on
//! the axis model and the quadrotor, what a Rust user would pick instead.
//!
//! Set up as close to our QP as it can express:
//! - the same discrete model, `HX = T + 1` state columns x(0)..x(T) and
//!   `HU = T` inputs u(0)..u(T-1) (on the axis model, in input-rate form,
//!   the state holds the applied input and the decision is its change);
//! - the reference is the target state xS at every stage (the input's
//!   reference 0), and the same boxes, hard here: on the states at x(1)..x(T)
//!   (the axis model's soft |v| <= 0.5 and run-time band on p, and its hard
//!   |u| <= 0.37; the quadrotor's |x| <= 5), and on the inputs at
//!   u(0)..u(T-1) (the quadrotor's |u| <= 0.4);
//! - the weights and the ADMM penalty of [`Setup`]: on the axis model the
//!   Hessian of our cost (Q = 2 q, R = 2 r) with rho = 10; on the quadrotor
//!   its own problem, the Q and R of tinympc-rs's examples/quadrotor.rs (our
//!   spec copies them: the same minimiser, tinympc-rs halving the quadratic
//!   forms), with rho = 100 (the example's 1 leaves |u| <= 0.4 broken by 0.55
//!   at the defaults); both penalties picked by a sweep ([`AXIS_RHO`],
//!   [`QUADROTOR_RHO`]); a fixed policy whose Riccati recursion is iterated
//!   [`RICCATI_ITERATIONS`] times when set up (not timed).
//!
//! What it cannot express: terminal equalities and our terminal weight (it
//! uses its own Riccati cost-to-go), soft constraints, and the disturbance
//! estimate w (its model has no affine term). Its constraint violation is
//! measured on its own predicted trajectory against the problem's rows,
//! like every other row's.
//!
//! Two rows: at its defaults (at most 50 iterations, tolerances 1e-2 checked
//! every 5), and at exactly 500 iterations (tolerances 0, so it never stops
//! early). Its duals and slacks are shifted by one stage between steps (its
//! own warm start).

use fastmpc_codegen::Problem;
use nalgebra_tinympc as na;
use tinympc_rs::policy::FixedPolicy;
use tinympc_rs::project::time::Ranged;
use tinympc_rs::{Constraint, ProjectMultiExt, ProjectSingleExt, Solution};

use super::StepSolver;
use crate::instances::Instance;
use crate::problems::ProblemId;

/// The axis model's ADMM penalty. Swept over 0.1, 0.3, 1, 3, 10, 30 on the
/// T = 20 sequence: the violation of |u| <= 0.37 at the defaults falls from
/// 0.54 (0.1) and 0.09 (1) to 0.026 (10) and 0.022 (30); 10 it is.
pub const AXIS_RHO: f64 = 10.0;
/// The quadrotor's. Swept over 1 (the `RHO` of tinympc-rs's
/// examples/quadrotor.rs), 3, 10, 30, 100, 300 on 60 steps of the T = 10
/// sequence: the largest violation of a hard row at the defaults falls from
/// 0.55 (1) and 0.23 (10) to 0.039 (100) and 0.031 (300), at 500 iterations
/// from 0.16 (1) to 8.4e-4 (100) and 1.8e-3 (300); 100 it is (of the order
/// of Q's largest entries, 100 and 400).
pub const QUADROTOR_RHO: f64 = 100.0;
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

/// How tinympc-rs is set up on one model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// Its Q and R are our q and r times this.
    pub weight_scale: f64,
    /// The ADMM penalty.
    pub rho: f64,
}

/// The tinympc-rs row for `problem` (the axis model and the quadrotor).
pub fn solver(problem: ProblemId, iterations: Iterations) -> Result<Box<dyn StepSolver>, String> {
    let axis = Setup {
        weight_scale: 2.0,
        rho: AXIS_RHO,
    };
    let quadrotor = Setup {
        weight_scale: 1.0,
        rho: QUADROTOR_RHO,
    };
    Ok(match problem {
        ProblemId::AxisT10 => Box::new(Tiny::<4, 1, 11, 10>::new(iterations, axis)),
        ProblemId::AxisT20 => Box::new(Tiny::<4, 1, 21, 20>::new(iterations, axis)),
        ProblemId::AxisT30 => Box::new(Tiny::<4, 1, 31, 30>::new(iterations, axis)),
        ProblemId::AxisT60 => Box::new(Tiny::<4, 1, 61, 60>::new(iterations, axis)),
        ProblemId::CrazyflieT10 => Box::new(Tiny::<12, 4, 11, 10>::new(iterations, quadrotor)),
        ProblemId::CrazyflieT20 => Box::new(Tiny::<12, 4, 21, 20>::new(iterations, quadrotor)),
        ProblemId::Planar | ProblemId::Masses => {
            return Err(
                "tinympc-rs runs on the axis model and the quadrotor only (boxes, no polytopes)"
                    .into(),
            );
        }
    })
}

type Bounds<const N: usize> = tinympc_rs::Box<f64, N>;
type BoxConstraint<const N: usize, const H: usize> = Constraint<f64, Ranged<Bounds<N>>, N, H>;
type Mpc<const NX: usize, const NU: usize, const HX: usize, const HU: usize> =
    tinympc_rs::Solver<f64, FixedPolicy<f64, NX, NU>, NX, NU, HX, HU>;

fn unbounded<const N: usize>() -> Bounds<N> {
    Bounds {
        lower: na::SVector::from_element(f64::NEG_INFINITY),
        upper: na::SVector::from_element(f64::INFINITY),
    }
}

/// One step's input in tinympc-rs's form.
struct TinyStep<const NX: usize, const NU: usize, const HX: usize> {
    x0: na::SVector<f64, NX>,
    reference: na::SMatrix<f64, NX, HX>,
    states: Bounds<NX>,
    inputs: Bounds<NU>,
}

/// The model and weights, in tinympc-rs's nalgebra.
struct TinyModel<const NX: usize, const NU: usize> {
    a: na::SMatrix<f64, NX, NX>,
    b: na::SMatrix<f64, NX, NU>,
    q: na::SMatrix<f64, NX, NX>,
    r: na::SMatrix<f64, NU, NU>,
}

pub struct Tiny<const NX: usize, const NU: usize, const HX: usize, const HU: usize> {
    iterations: Iterations,
    setup: Setup,
    model: Option<TinyModel<NX, NU>>,
    /// Whether the problem has rows on the inputs (else none are passed).
    input_rows: bool,
    mpc: Option<Mpc<NX, NU, HX, HU>>,
    states: [BoxConstraint<NX, HX>; 1],
    inputs: [BoxConstraint<NU, HU>; 1],
    steps: Vec<TinyStep<NX, NU, HX>>,
    z: Vec<f64>,
}

impl<const NX: usize, const NU: usize, const HX: usize, const HU: usize> Tiny<NX, NU, HX, HU> {
    fn new(iterations: Iterations, setup: Setup) -> Self {
        Tiny {
            iterations,
            setup,
            model: None,
            input_rows: false,
            mpc: None,
            states: [unbounded().time_ranged(1..HX).constraint_owned()],
            inputs: [unbounded().time_ranged(0..HU).constraint_owned()],
            steps: Vec::new(),
            z: Vec::new(),
        }
    }

    /// A solver with its cached Riccati solution and our iteration setting.
    fn set_up(&mut self) -> Result<(), String> {
        let Some(m) = &self.model else {
            return Ok(());
        };
        let policy = FixedPolicy::new(
            self.setup.rho,
            RICCATI_ITERATIONS,
            &m.a,
            &m.b,
            &m.q,
            &m.r,
            &na::SMatrix::zeros(),
        )
        .map_err(|e| format!("tinympc-rs policy: {e:?}"))?;
        let mut mpc = Mpc::<NX, NU, HX, HU>::new(m.a, m.b, policy);
        if let Iterations::Fixed(n) = self.iterations {
            mpc.config.max_iter = n;
            mpc.config.prim_tol = 0.0;
            mpc.config.dual_tol = 0.0;
        }
        self.mpc = Some(mpc);
        self.states[0].reset();
        self.inputs[0].reset();
        Ok(())
    }

    /// Our z from tinympc-rs's prediction.
    fn fill_z(z: &mut [f64], solution: &Solution<'_, f64, NX, NU, HX, HU>) {
        for k in 0..HU {
            let at = k * (NX + NU);
            z[at..at + NU].copy_from_slice(solution.u_prediction(k).as_slice());
            let x = solution.x_prediction(k + 1);
            z[at + NU..at + NU + NX].copy_from_slice(x.as_slice());
        }
    }
}

/// The per-variable boxes `[lower, upper]` of one instance's rows: the
/// states' from stage 1's rows on x(1), the inputs' from stage 0's rows on
/// du(0) (the same at every stage); an error for rows a box cannot hold.
fn stage_boxes<const NX: usize, const NU: usize>(
    instance: &Instance,
) -> Result<(Bounds<NX>, Bounds<NU>), String> {
    fn tighten<const N: usize>(bounds: &mut Bounds<N>, i: usize, c: f64, rhs: f64) {
        if c > 0.0 {
            bounds.upper[i] = bounds.upper[i].min(rhs / c);
        } else {
            bounds.lower[i] = bounds.lower[i].max(rhs / c);
        }
    }
    let single = |a: &[f64]| -> Result<(usize, f64), String> {
        let terms: Vec<(usize, f64)> = a
            .iter()
            .enumerate()
            .filter(|(_, a)| **a != 0.0)
            .map(|(i, a)| (i, *a))
            .collect();
        match terms.as_slice() {
            [term] => Ok(*term),
            _ => Err("tinympc-rs: a stage row is not a box on one variable".into()),
        }
    };
    let (mut states, mut inputs) = (unbounded::<NX>(), unbounded::<NU>());
    for row in &instance.structured.stages[1].rows {
        // Rows on du(1) repeat stage 0's.
        match single(row.a.as_slice())? {
            (i, c) if i < NX => tighten(&mut states, i, c, row.rhs),
            _ => {}
        }
    }
    for row in &instance.structured.stages[0].rows {
        let (i, c) = single(row.a.as_slice())?;
        tighten(&mut inputs, i, c, row.rhs);
    }
    Ok((states, inputs))
}

impl<const NX: usize, const NU: usize, const HX: usize, const HU: usize> StepSolver
    for Tiny<NX, NU, HX, HU>
{
    fn clear(&mut self) {
        self.model = None;
        self.mpc = None;
        self.steps.clear();
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        if (problem.nx(), problem.nu(), problem.horizon) != (NX, NU, HU) || HX != HU + 1 {
            return Err(format!(
                "tinympc-rs bench: {} is not a model with {NX} states and {NU} inputs at T = {HU}",
                problem.name
            ));
        }
        let (states, inputs) = stage_boxes(instance)?;
        let i = instance;
        self.steps.push(TinyStep {
            x0: na::SVector::from_fn(|r, _| i.params.x0[r]),
            reference: na::SMatrix::from_fn(|r, _| i.params.target[r]),
            states,
            inputs,
        });
        if self.model.is_none() {
            let scale = self.setup.weight_scale;
            self.model = Some(TinyModel {
                a: na::SMatrix::from_fn(|i, j| problem.model.a[(i, j)]),
                b: na::SMatrix::from_fn(|i, j| problem.model.b[(i, j)]),
                q: na::SMatrix::from_fn(|i, j| scale * problem.q[(i, j)]),
                r: na::SMatrix::from_fn(|i, j| scale * problem.r[(i, j)]),
            });
            self.input_rows = !instance.structured.stages[0].rows.is_empty();
            self.z = vec![0.0; problem.nz()];
            self.set_up()?;
        }
        Ok(self.steps.len() - 1)
    }

    fn reset(&mut self) {
        if let Err(message) = self.set_up() {
            eprintln!("warning: {message}");
        }
    }

    fn step(&mut self, index: usize) {
        let Some(mpc) = &mut self.mpc else {
            return;
        };
        let step = &self.steps[index];
        self.states[0].projector_mut().projector = step.states;
        self.inputs[0].projector_mut().projector = step.inputs;
        let problem = mpc
            .initial_condition(step.x0)
            .x_reference(&step.reference)
            .x_constraints(&mut self.states[..]);
        if self.input_rows {
            let solution = problem.u_constraints(&mut self.inputs[..]).solve();
            std::hint::black_box(solution.iterations);
            Self::fill_z(&mut self.z, &solution);
        } else {
            let solution = problem.solve();
            std::hint::black_box(solution.iterations);
            Self::fill_z(&mut self.z, &solution);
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

    /// The boxes handed to tinympc-rs are the specs': on the axis model
    /// |v| <= 0.5, |u| <= 0.37, the run-time band on p, nothing on a and no
    /// input rows; on the quadrotor |x| <= 5 and |u| <= 0.4.
    #[test]
    fn boxes_are_the_specs() {
        let id = ProblemId::AxisT20;
        let problem = id.load().expect("the axis spec");
        for instance in &closed_loop(id, &problem, 3) {
            let (b, u) = stage_boxes::<4, 1>(instance).expect("the axis rows are boxes");
            let (lower_p, upper_p) = (instance.params.bounds[0], instance.params.bounds[1]);
            let inf = f64::INFINITY;
            assert_eq!(b.lower.as_slice(), &[lower_p, -0.5, -inf, -0.37]);
            assert_eq!(b.upper.as_slice(), &[upper_p, 0.5, inf, 0.37]);
            assert_eq!((u.lower[0], u.upper[0]), (-inf, inf));
        }
        let id = ProblemId::CrazyflieT10;
        let problem = id.load().expect("the quadrotor spec");
        for instance in &closed_loop(id, &problem, 3) {
            let (b, u) = stage_boxes::<12, 4>(instance).expect("the quadrotor rows are boxes");
            assert_eq!((b.lower, b.upper), ([-5.0; 12].into(), [5.0; 12].into()));
            assert_eq!((u.lower, u.upper), ([-0.4; 4].into(), [0.4; 4].into()));
        }
        assert!(solver(ProblemId::Planar, Iterations::Default).is_err());
    }
}
