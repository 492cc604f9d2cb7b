//! Both factorisations of the Newton system (Schur complement and Riccati
//! recursion) on every shipped model: the interpreted description equals the
//! reference bit for bit, iteration by iteration, for each; and the two give
//! the same Newton step, which equals a dense LU solve of the KKT system.

use fastmpc_codegen::describe::{self, Kernels, Options, interp};
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::spec::problem::{Factorization, Settings};
use fastmpc_codegen::{Problem, StructuredQp};
use fastmpc_tests::{dense_newton_step, load_model, random_params, seeded};
use nalgebra::DVector;

const MODELS: [&str; 3] = ["ardrone_axis", "ardrone_planar", "masses"];
const INSTANCES: u64 = 100;

fn with(problem: &Problem, f: Factorization) -> Problem {
    let mut p = problem.clone();
    p.settings = Settings {
        factorization: f,
        ..p.settings
    };
    p
}

/// (z, s, nu) of an interpreted solver in the reference's order.
fn flat(m: &interp::Machine, program: &describe::Program, problem: &Problem) -> Vec<f64> {
    let l = &program.layout;
    let (x, du) = (&m.arrays[l.x.0], &m.arrays[l.du.0]);
    let mut out = Vec::new();
    for k in 0..problem.horizon {
        out.extend_from_slice(&du[k]);
        out.extend_from_slice(&x[k + 1]);
    }
    if let Some(s) = l.slack {
        for k in 0..=problem.horizon {
            out.extend_from_slice(&m.arrays[s.0][k][..l.soft_rows[k]]);
        }
    }
    for k in 0..problem.horizon {
        out.extend_from_slice(&m.arrays[l.nu.0][k]);
    }
    if let Some(nf) = l.nu_terminal {
        out.extend_from_slice(&m.arrays[nf.0][0]);
    }
    out
}

fn reference_flat(r: &ReferenceSolver) -> Vec<f64> {
    r.z()
        .iter()
        .chain(r.slacks().iter())
        .chain(r.nu().iter())
        .copied()
        .collect()
}

/// Run `problem` with the reference and the interpreted description of
/// `options` side by side on `instances` random instances: equal bit for
/// bit after every iteration.
fn assert_interpreted_equals_reference(problem: &Problem, options: Options, instances: u64) {
    let (name, f) = (&problem.name, problem.settings.factorization);
    let program = describe::describe(problem, options)
        .unwrap_or_else(|e| panic!("{name} {f:?} {options:?}: {e}"));
    let mut rng = seeded(77);
    for instance in 0..instances {
        let params = random_params(problem, &mut rng);
        let qp = StructuredQp::new(problem, &params);
        let pv = interp::param_values(problem, &params);
        let mut reference = ReferenceSolver::new(problem);
        let mut machine = interp::Machine::new(&program);
        reference.start(&params);
        machine.run(&program, program.layout.start, &pv, 0);
        for it in 1..=problem.settings.iterations {
            reference.iterate(&qp);
            machine.run(&program, program.layout.iterate, &pv, 0);
            assert_eq!(
                flat(&machine, &program, problem),
                reference_flat(&reference),
                "{name} {f:?} {options:?} instance {instance} iteration {it}"
            );
        }
    }
}

#[test]
fn interpreted_description_equals_the_reference_for_both_factorizations() {
    for name in MODELS {
        for f in [Factorization::Schur, Factorization::Riccati] {
            let problem = with(&load_model(name), f);
            assert_interpreted_equals_reference(&problem, Options::default(), INSTANCES);
        }
    }
}

/// The dense loop kernels (forced on every block that has one, so the check
/// is cheap on the small models): the Riccati recursion on kernels, and the
/// matrix-vector kernels of the residuals and the start under both
/// factorisations, equal the reference bit for bit.
#[test]
fn interpreted_kernels_equal_the_reference() {
    let options = Options {
        kernels: Kernels::Always,
        ..Options::default()
    };
    for name in MODELS {
        for f in [Factorization::Schur, Factorization::Riccati] {
            let problem = with(&load_model(name), f);
            assert_interpreted_equals_reference(&problem, options, 30);
        }
    }
}

fn join(a: &DVector<f64>, b: &DVector<f64>) -> Vec<f64> {
    a.iter().chain(b.iter()).copied().collect()
}

#[test]
fn riccati_step_equals_the_schur_step_and_the_dense_kkt_solve() {
    for name in MODELS {
        let problem = load_model(name);
        let schur = with(&problem, Factorization::Schur);
        let riccati = with(&problem, Factorization::Riccati);
        let mut rng = seeded(78);
        for instance in 0..20 {
            let params = random_params(&problem, &mut rng);
            let qp = StructuredQp::new(&problem, &params);
            let flat_qp = export_qp(&problem, &params);
            let mut a = ReferenceSolver::new(&schur);
            a.start(&params);
            for it in 0..4 {
                let mut b = a.clone();
                b.set_settings(riccati.settings);
                let (dz_s, ds_s, dnu_s) = a.newton_step(&qp);
                let (dz_r, ds_r, dnu_r) = b.newton_step(&qp);
                let x: Vec<f64> = a.z().iter().chain(a.slacks().iter()).copied().collect();
                let (dx, dnu) = dense_newton_step(&flat_qp, &x, a.nu().as_slice(), a.kappa())
                    .expect("the KKT matrix is non-singular");
                for (what, mine, nu_mine) in [
                    ("schur", join(&dz_s, &ds_s), &dnu_s),
                    ("riccati", join(&dz_r, &ds_r), &dnu_r),
                ] {
                    let ex = (DVector::from_vec(mine) - &dx).amax() / (1.0 + dx.amax());
                    let en = (nu_mine - &dnu).amax() / (1.0 + dnu.amax());
                    assert!(
                        ex <= 1e-9 && en <= 1e-9,
                        "{name} instance {instance} iteration {it} {what}: dz {ex:.2e}, dnu {en:.2e}"
                    );
                }
                a.iterate(&qp);
            }
        }
    }
}

/// A spec whose Phi pivot is zero at run time: `s1` has no weight and only a
/// polytope row whose coefficients arrive at run time; with coefficient 0 on
/// s1 its pivot is exactly 0. Both the reference and the description take no
/// step (capped), and the description reports the failed factorisation.
#[test]
fn a_zero_pivot_gives_no_direction_in_both() {
    let text = r#"
name = "pivot"
horizon = 4
[model]
kind = "discrete"
a = [[1.0, 0.1], [0.0, 1.0]]
b = [[0.0], [0.1]]
[cost]
q = [1.0, 0.0]
r = [1.0]
[[polytopes]]
on = ["x1", "x2"]
rows = 1
soft = { rho1 = 10.0, rho2 = 10.0 }
[[boxes]]
on = "x1"
lower = -5.0
upper = 5.0
[solver]
factorization = "schur"
"#;
    let problem = fastmpc_codegen::parse(text, "pivot.toml").expect("the spec is valid");
    let program = describe::describe(&problem, Options::default()).expect("describes");
    let mut params = fastmpc_codegen::Params::zeros(&problem);
    params.x0[0] = 0.5;
    for stage in &mut params.polytopes[0] {
        stage.a[(0, 0)] = 1.0;
        stage.a[(0, 1)] = 0.0;
        stage.b[0] = 1.0;
    }
    let qp = StructuredQp::new(&problem, &params);
    let pv = interp::param_values(&problem, &params);
    let mut reference = ReferenceSolver::new(&problem);
    let mut machine = interp::Machine::new(&program);
    reference.start(&params);
    machine.run(&program, program.layout.start, &pv, 0);
    let before = reference_flat(&reference);
    let info = reference.iterate(&qp);
    machine.run(&program, program.layout.iterate, &pv, 0);
    assert!(
        !info.factored && info.step == 0.0 && info.capped,
        "{info:?}"
    );
    assert_eq!(
        reference_flat(&reference),
        before,
        "the reference did not move"
    );
    assert_eq!(
        flat(&machine, &program, &problem),
        before,
        "the description did not move"
    );
    let l = &program.layout;
    assert_eq!(machine.scalars[l.status_capped.0], 1.0);
    assert_eq!(machine.scalars[l.status_factored.0], 0.0);
}
