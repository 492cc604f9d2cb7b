//! The generated Rust solvers against the reference solver and the
//! interpreter of the solver description: iteration by iteration on seeded
//! random instances, bit for bit (the point after every iteration, the
//! residuals and the status code), and over a closed loop with warm starts.

use fastmpc_codegen::describe::{self, interp};
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::{Params, Problem, StructuredQp};
use fastmpc_tests::{load_model, outside_start, random_params, seeded};
use nalgebra::DVector;

/// `max |a - b| <= tol * max(1, max |b|)`.
fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= tol * scale,
        "{what}: max difference {err:.3e} > {tol:.0e} * {scale:.3e}\n  got      {a:?}\n  expected {b:?}"
    );
}

/// The state of a generated solver as flat (z, s, nu) in the reference's order.
struct Flat {
    z: Vec<f64>,
    s: Vec<f64>,
    nu: Vec<f64>,
}

macro_rules! generated_model {
    ($m:ident) => {
        mod $m {
            use super::{Flat, Problem, ReferenceSolver, StructuredQp, set_polytopes};
            pub use fastmpc_generated::$m::{HORIZON, Params, SOFT_ROWS, Solver};

            pub fn params(problem: &Problem, p: &fastmpc_codegen::Params) -> Params {
                let mut g = Params::zeroed();
                g.x0.copy_from_slice(p.x0.as_slice());
                g.w.copy_from_slice(p.w.as_slice());
                g.target.copy_from_slice(p.target.as_slice());
                for (slot, field) in g.bounds_mut().into_iter().enumerate() {
                    *field = p.bounds[slot];
                }
                set_polytopes(problem, p, &mut g);
                g
            }

            /// Both solvers started on `p`, with the QP the reference iterates on.
            pub fn started(
                problem: &Problem,
                p: &fastmpc_codegen::Params,
            ) -> (StructuredQp, Params, ReferenceSolver, Solver) {
                let (qp, gp) = (StructuredQp::new(problem, p), params(problem, p));
                let mut reference = ReferenceSolver::new(problem);
                let mut generated = Solver::new();
                reference.start(p);
                generated.start(&gp);
                (qp, gp, reference, generated)
            }

            pub fn flat(s: &Solver) -> Flat {
                let mut z = Vec::new();
                let (x, du) = (s.states(), s.inputs());
                for k in 0..HORIZON {
                    z.extend_from_slice(&du[k]);
                    z.extend_from_slice(&x[k]);
                }
                let slacks = s.slacks();
                let sl = (0..=HORIZON)
                    .flat_map(|k| slacks[k][..SOFT_ROWS[k]].to_vec())
                    .collect();
                let mut nu: Vec<f64> = s.multipliers().iter().flatten().copied().collect();
                nu.extend_from_slice(&s.terminal_multipliers());
                Flat { z, s: sl, nu }
            }
        }
    };
}

generated_model!(ardrone_axis);
generated_model!(ardrone_planar);
generated_model!(masses);
generated_model!(crazyflie);
generated_model!(crazyflie_t20);

fn set_polytopes<P: SetPolytopes>(problem: &Problem, p: &Params, g: &mut P) {
    g.set(problem, p);
}

trait SetPolytopes {
    fn set(&mut self, problem: &Problem, p: &Params);
}
impl SetPolytopes for fastmpc_generated::ardrone_axis::Params {
    fn set(&mut self, _: &Problem, _: &Params) {}
}
impl SetPolytopes for fastmpc_generated::masses::Params {
    fn set(&mut self, _: &Problem, _: &Params) {}
}
impl SetPolytopes for fastmpc_generated::crazyflie::Params {
    fn set(&mut self, _: &Problem, _: &Params) {}
}
impl SetPolytopes for fastmpc_generated::crazyflie_t20::Params {
    fn set(&mut self, _: &Problem, _: &Params) {}
}
impl SetPolytopes for fastmpc_generated::ardrone_planar::Params {
    fn set(&mut self, problem: &Problem, p: &Params) {
        let g = &problem.polytopes[0];
        for (k, st) in p.polytopes[0].iter().enumerate() {
            for r in 0..g.rows {
                for c in 0..g.states.len() {
                    self.polytope0_a[k][r][c] = st.a[(r, c)];
                }
                self.polytope0_b[k][r] = st.b[r];
            }
        }
    }
}

/// Nalgebra vector as a slice.
fn v(x: &DVector<f64>) -> &[f64] {
    x.as_slice()
}

/// z, the slacks and the multipliers: the 1e-12 relative. The
/// reference follows the generated code's order of operations (L D L',
/// carried residuals; reference/newton.rs), so the two agree to rounding
/// (measured: bit for bit on these instances); a solver that differs in the
/// order of its sums differs in nu by up to ~1e-11, Y's conditioning with
/// barrier curvatures up to 1e6.
const TOL: f64 = 1e-12;

/// `a` and `b` equal bit for bit.
fn assert_bits(what: &str, a: &[f64], b: &[f64]) {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    if bits(a) != bits(b) {
        let i = a
            .iter()
            .zip(b)
            .position(|(x, y)| x.to_bits() != y.to_bits())
            .unwrap_or(a.len().min(b.len()));
        panic!(
            "{what}: not bit for bit (lengths {} and {}; first difference at {i}: {:?} vs {:?})",
            a.len(),
            b.len(),
            a.get(i),
            b.get(i)
        );
    }
}

/// z, the slacks and nu of a generated solver equal the reference's bit
/// for bit (the README's claim; TOL is the older bound, kept for
/// the closed loop below).
fn assert_same_point(what: &str, f: &Flat, reference: &ReferenceSolver) {
    assert_bits(&format!("{what}: z"), &f.z, v(reference.z()));
    assert_bits(&format!("{what}: s"), &f.s, v(reference.slacks()));
    assert_bits(&format!("{what}: nu"), &f.nu, v(reference.nu()));
}

macro_rules! iteration_by_iteration {
    ($test:ident, $m:ident, $name:literal, $instances:expr) => {
        #[test]
        fn $test() {
            let problem = load_model($name);
            let mut rng = seeded(0xfa57 ^ $instances);
            let iterations = problem.settings.iterations;
            for instance in 0..$instances {
                let params = random_params(&problem, &mut rng);
                let (qp, gp, mut reference, mut generated) = $m::started(&problem, &params);
                for it in 0..=iterations {
                    if it > 0 {
                        reference.iterate(&qp);
                        generated.iterate(&gp);
                    }
                    let what = format!("{} instance {instance} after {it} iterations", $name);
                    assert_same_point(&what, &$m::flat(&generated), &reference);
                }
                generated.finish(&gp);
                let (gs, rs) = (generated.status(), reference.status(&qp));
                assert_bits(
                    &format!("{} instance {instance}: residuals", $name),
                    &[gs.primal_residual, gs.dual_residual, gs.start_residual],
                    &[rs.primal_residual, rs.dual_residual, rs.start_residual],
                );
                assert_eq!(
                    gs.code as u8, rs.code as u8,
                    "{} instance {instance}: status code",
                    $name
                );
                assert_eq!(
                    gs.line_search_capped, rs.line_search_capped,
                    "{} instance {instance}: capped",
                    $name
                );
                assert_eq!(gs.iterations, rs.iterations);
                assert_eq!(gs.finite, rs.finite);
            }
        }
    };
}

iteration_by_iteration!(
    axis_matches_reference_iteration_by_iteration,
    ardrone_axis,
    "ardrone_axis",
    500
);
iteration_by_iteration!(
    planar_matches_reference_iteration_by_iteration,
    ardrone_planar,
    "ardrone_planar",
    500
);
iteration_by_iteration!(
    masses_matches_reference_iteration_by_iteration,
    masses,
    "masses",
    500
);
iteration_by_iteration!(
    crazyflie_matches_reference_iteration_by_iteration,
    crazyflie,
    "crazyflie",
    500
);
// Fewer: the same code at another horizon, and the dense reference costs
// four times the T = 10 one per iteration.
iteration_by_iteration!(
    crazyflie_t20_matches_reference_iteration_by_iteration,
    crazyflie_t20,
    "crazyflie_t20",
    100
);

/// The compiled module runs exactly the program the interpreter runs.
#[test]
fn compiled_axis_equals_interpreted_description_bit_for_bit() {
    let problem = load_model("ardrone_axis");
    let program = describe::describe(&problem, Default::default()).expect("describes");
    let mut rng = seeded(7);
    let mut machine = interp::Machine::new(&program).expect("a valid description");
    let mut generated = ardrone_axis::Solver::new();
    for step in 0..50 {
        let params = random_params(&problem, &mut rng);
        machine.run(
            &program,
            program.layout.solve,
            &interp::param_values(&problem, &params),
            program.iterations,
        );
        let _ = generated.solve(&ardrone_axis::params(&problem, &params));
        let x: Vec<f64> = generated.states().iter().flatten().copied().collect();
        let xi: Vec<f64> = machine.arrays[program.layout.x.0][1..]
            .iter()
            .flatten()
            .copied()
            .collect();
        assert_eq!(x, xi, "step {step}");
    }
}

/// 200 closed-loop steps of a setpoint change on the axis model with warm
/// starts: the plant is the discrete model itself, the generated solver and
/// the reference each fly their own loop, and they agree at every step.
#[test]
fn axis_closed_loop_setpoint_change_agrees_at_every_step() {
    let problem = load_model("ardrone_axis");
    let (nx, nu) = (problem.nx(), problem.nu());
    let mut reference = ReferenceSolver::new(&problem);
    let mut generated = ardrone_axis::Solver::new();
    let mut x_ref = DVector::zeros(nx);
    let mut x_gen = DVector::zeros(nx);
    let a = &problem.model.a;
    let b = &problem.model.b;
    let mut moved = 0.0f64;
    for step in 0..200 {
        let setpoint = if step < 20 { 0.0 } else { 1.5 };
        let mut params = Params::zeros(&problem);
        params.bounds = vec![-2.0, 2.0];
        params.target = fastmpc_codegen::instance::target::target_state(
            &problem,
            &DVector::from_element(1, setpoint),
            &DVector::zeros(nx),
        );
        params.x0 = x_ref.clone();
        let rs = reference.solve(&params);
        params.x0 = x_gen.clone();
        let gs = generated.solve(&ardrone_axis::params(&problem, &params));
        assert!(rs.is_good() && gs.is_good(), "step {step}: {rs:?} {gs:?}");
        let du_ref = reference.first_input();
        let du_gen = DVector::from_column_slice(&generated.first_input());
        assert_close(
            &format!("step {step}: du(0)"),
            du_gen.as_slice(),
            du_ref.as_slice(),
            TOL,
        );
        x_ref = a * &x_ref + b * &du_ref;
        x_gen = a * &x_gen + b * &du_gen;
        assert_close(
            &format!("step {step}: x"),
            x_gen.as_slice(),
            x_ref.as_slice(),
            TOL,
        );
        moved = moved.max(x_ref[0]);
        assert_eq!(du_ref.len(), nu);
    }
    // The loop really tracked the new setpoint (the test is not vacuous).
    assert!(
        (x_ref[0] - 1.5).abs() < 0.05 && moved > 1.4,
        "final position {}",
        x_ref[0]
    );
}

/// A start metres outside the soft rows (operating band or region, speed
/// limit): the Newton step wants to cross the boundaries many times over, so
/// phase 1's M shrinks are not enough and the fraction-to-the-boundary step
/// is taken. Both solvers move, agree at every iteration, and the residual
/// falls at every iteration (before this rule, nothing moved and du(0)
/// stayed 0).
macro_rules! far_outside_start {
    ($test:ident, $m:ident, $name:literal) => {
        #[test]
        fn $test() {
            let problem = load_model($name);
            let iterations = problem.settings.iterations;
            let mut fraction_steps = 0;
            for i in 0..40 {
                let params = outside_start(&problem, 4000 + i);
                let (qp, gp, mut reference, mut generated) = $m::started(&problem, &params);
                let start = reference.z().clone();
                for it in 1..=iterations {
                    let info = reference.iterate(&qp);
                    generated.iterate(&gp);
                    assert!(
                        info.step > 0.0 && info.residual_after < info.residual_before,
                        "{} seed {i} iteration {it}: {info:?}",
                        $name
                    );
                    fraction_steps += usize::from(info.to_boundary);
                    let what = format!("{} outside start {i} after {it} iterations", $name);
                    assert_same_point(&what, &$m::flat(&generated), &reference);
                }
                generated.finish(&gp);
                let (gs, rs) = (generated.status(), reference.status(&qp));
                assert_eq!(gs.line_search_capped, rs.line_search_capped);
                assert!(
                    (reference.z() - &start).amax() > 0.1,
                    "{} seed {i}: the plan hardly moved",
                    $name
                );
            }
            // The instances do exercise the fraction-to-the-boundary step.
            assert!(fraction_steps > 0, "{}", $name);
        }
    };
}

far_outside_start!(
    axis_far_outside_start_moves_and_agrees,
    ardrone_axis,
    "ardrone_axis"
);
far_outside_start!(
    planar_far_outside_start_moves_and_agrees,
    ardrone_planar,
    "ardrone_planar"
);

/// `check_params` gives its verdict (`params_accepted`), as the reference's
/// `check_params` does: a NaN in x0 and crossed run-time bounds are refused,
/// the sane parameters accepted; a refused solve is `InvalidParams`.
#[test]
fn check_params_gives_its_verdict_as_the_reference_does() {
    let problem = load_model("ardrone_axis");
    let reference = ReferenceSolver::new(&problem);
    let mut generated = ardrone_axis::Solver::new();
    let sane = fastmpc_codegen::instance::params_file::default_params(&problem);
    let mut nan = sane.clone();
    nan.x0[1] = f64::NAN;
    let mut crossed = sane.clone();
    crossed.bounds = vec![1.0, -1.0];
    for (what, params, accepted) in [
        ("sane", &sane, true),
        ("NaN x0", &nan, false),
        ("crossed", &crossed, false),
    ] {
        assert_eq!(
            reference.check_params(params),
            accepted,
            "{what}: reference"
        );
        let status = generated.solve(&ardrone_axis::params(&problem, params));
        assert_eq!(generated.params_accepted(), accepted, "{what}: generated");
        assert_eq!(
            status.code == fastmpc_generated::ardrone_axis::StatusCode::InvalidParams,
            !accepted,
            "{what}: {status:?}"
        );
    }
}
