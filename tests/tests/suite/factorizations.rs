//! Both factorisations of the Newton system (Schur complement and Riccati
//! recursion) on every shipped model: the interpreted description equals the
//! reference bit for bit, iteration by iteration, for each; and the two give
//! the same Newton step, which equals a dense LU solve of the KKT system.
//! The dense LU check runs on seeded random specs too (issue 12 item 4;
//! `FASTMPC_RANDOM_SPECS=N` specs of each family, default [`RANDOM_SPECS`]).

use fastmpc_codegen::describe::{self, Kernels, Options, interp};
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::pipeline;
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::spec::problem::{Factorization, Settings};
use fastmpc_codegen::{Problem, StructuredQp};
use fastmpc_tests::random_spec::{Family, random_spec};
use fastmpc_tests::{
    MachinePoint, ZERO_PIVOT_SPEC, dense_kkt, dense_newton_step, load_model, random_params, seeded,
    zero_pivot_params,
};
use nalgebra::{DMatrix, DVector};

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
/// The interpreter's point (z, s, nu) in one vector.
fn flat(m: &interp::Machine, program: &describe::Program, problem: &Problem) -> Vec<f64> {
    MachinePoint::read(m, program, problem).flat()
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
        let mut machine = interp::Machine::new(&program).expect("a valid description");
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

/// The register-blocked kernels' edge tiles (`describe/kernel.rs`: tiles
/// of 4, and one smaller tile for the indices left over): seeded random
/// specs whose stage width is more than one tile and not a multiple of it,
/// with every dense block on kernels, equal the reference bit for bit
/// under both factorisations (Schur where its pivots are structurally
/// non-zero).
#[test]
fn kernel_edge_tiles_equal_the_reference() {
    let options = Options {
        kernels: Kernels::Always,
        ..Options::default()
    };
    let (mut covered, mut widths) = (0, Vec::new());
    for seed in 0..400 {
        let spec = random_spec(seed, Family::Comparable);
        let Ok(problem) = spec.parse() else { continue };
        let nx = problem.nx();
        if nx <= 4 || nx.is_multiple_of(4) {
            continue;
        }
        for f in [Factorization::Riccati, Factorization::Schur] {
            let problem = with(&problem, f);
            if f == Factorization::Schur && describe::describe(&problem, options).is_err() {
                continue;
            }
            assert_interpreted_equals_reference(&problem, options, 3);
        }
        widths.push((nx, problem.nu()));
        covered += 1;
        if covered == 6 {
            break;
        }
    }
    assert_eq!(covered, 6, "six specs with edge tiles (found {widths:?})");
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
    let problem =
        fastmpc_codegen::spec::parse(ZERO_PIVOT_SPEC, "pivot.toml").expect("the spec is valid");
    let program = describe::describe(&problem, Options::default()).expect("describes");
    let params = zero_pivot_params(&problem);
    let qp = StructuredQp::new(&problem, &params);
    let pv = interp::param_values(&problem, &params);
    let mut reference = ReferenceSolver::new(&problem);
    let mut machine = interp::Machine::new(&program).expect("a valid description");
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

// ---- random specs (issue 12 item 4) -----------------------------------------

/// Random specs of each family in the default run (the same
/// `FASTMPC_RANDOM_SPECS` as `random_specs.rs` sets it).
const RANDOM_SPECS: u64 = 60;
/// Largest KKT system (`n + n_eq`) solved densely.
const DENSE_KKT_MAX: usize = 800;
/// Row-wise backward error a Newton step must reach where the KKT system is
/// too ill-conditioned for two exact solvers to agree to 1e-9.
const BACKWARD_TOLERANCE: f64 = 1e-10;

/// Row-wise backward error of `x` in `K x = b`:
/// `max_i |(K x - b)_i| / (max_j |K_ij| |x|_inf + |b_i|)`: about 1e-17 for an
/// exact solver on a well-conditioned system, O(1) for a wrong step.
fn backward_error(k: &DMatrix<f64>, b: &DVector<f64>, x: &DVector<f64>) -> f64 {
    let r = k * x - b;
    let size = x.amax();
    (0..r.len())
        .map(|i| r[i].abs() / (k.row(i).amax() * size + b[i].abs()))
        .fold(0.0, f64::max)
}

/// The Newton step of `solver` against the dense LU solve of the KKT system
/// at its point: `None` when it matches (to 1e-9 relative, or, on an
/// ill-conditioned system, to a backward error of [`BACKWARD_TOLERANCE`];
/// `ill` is then set), else what differs.
fn step_against_dense(
    solver: &ReferenceSolver,
    qp: &StructuredQp,
    flat_qp: &fastmpc_codegen::instance::export::FlatQp,
    ill: &mut bool,
) -> Option<String> {
    let x: Vec<f64> = solver
        .z()
        .iter()
        .chain(solver.slacks().iter())
        .copied()
        .collect();
    let (nu, kappa) = (solver.nu().as_slice(), solver.kappa());
    let Some((dx, dnu)) = dense_newton_step(flat_qp, &x, nu, kappa) else {
        return Some("the dense KKT matrix is singular".into());
    };
    let (dz, ds, dnu_mine) = solver.newton_step(qp);
    if dz.iter().any(|v| !v.is_finite()) {
        return Some(format!(
            "no direction (a pivot not positive); the dense LU's |dx| = {:e}",
            dx.amax()
        ));
    }
    let dx_mine = DVector::from_vec(join(&dz, &ds));
    let ex = (&dx_mine - &dx).amax() / (1.0 + dx.amax());
    let en = (&dnu_mine - &dnu).amax() / (1.0 + dnu.amax());
    if ex <= 1e-9 && en <= 1e-9 {
        return None;
    }
    let (kkt, rhs) = dense_kkt(flat_qp, &x, nu, kappa);
    let stacked = |a: &DVector<f64>, b: &DVector<f64>| DVector::from_vec(join(a, b));
    let mine = backward_error(&kkt, &rhs, &stacked(&dx_mine, &dnu_mine));
    let lu = backward_error(&kkt, &rhs, &stacked(&dx, &dnu));
    *ill = true;
    (mine > BACKWARD_TOLERANCE).then(|| {
        format!("dz {ex:.2e}, dnu {en:.2e} off the dense LU; backward error {mine:e} (LU's {lu:e})")
    })
}

/// On seeded random specs (`fastmpc_tests::random_spec`, both families):
/// the reference's Newton step, with the factorisation auto picks and with
/// the other one where it applies, equals the dense LU solve of the KKT
/// system at the start and after one and two iterations.
#[test]
fn newton_step_matches_dense_kkt_on_random_specs_for_both_factorizations() {
    let count = std::env::var("FASTMPC_RANDOM_SPECS")
        .ok()
        .map_or(RANDOM_SPECS, |v| {
            v.parse().expect("FASTMPC_RANDOM_SPECS: a number")
        });
    let mut failures = Vec::new();
    let (mut checked, mut both, mut too_large, mut ill_conditioned) = (0, 0, 0, 0);
    for family in [Family::Any, Family::Comparable] {
        for seed in 0..count {
            let spec = random_spec(seed, family);
            let accepted = pipeline::parse(&spec.text, &spec.file_name(), Options::default())
                .unwrap_or_else(|e| panic!("seed {seed} {family:?} refused: {e}"));
            let problem = accepted.problem;
            let params = random_params(&problem, &mut seeded(seed));
            let flat_qp = export_qp(&problem, &params);
            if flat_qp.n + flat_qp.n_eq > DENSE_KKT_MAX {
                too_large += 1;
                continue;
            }
            let qp = StructuredQp::new(&problem, &params);
            let mut factorizations = vec![accepted.program.factorization];
            let other = match accepted.program.factorization {
                Factorization::Schur => Factorization::Riccati,
                _ => Factorization::Schur,
            };
            if describe::describe_with(&problem, Options::default(), other).is_ok() {
                factorizations.push(other);
            }
            let mut ill = false;
            // Both factorisations at the same points: those auto's pick walks through.
            let mut solver = ReferenceSolver::new(&problem);
            solver.start(&params);
            'iterations: for iteration in 0..3 {
                for &f in &factorizations {
                    let mut s = solver.clone();
                    s.set_settings(with(&problem, f).settings);
                    if let Some(e) = step_against_dense(&s, &qp, &flat_qp, &mut ill) {
                        failures.push(format!(
                            "seed {seed} {family:?} ({}) {} iteration {iteration}: {e}",
                            spec.summary,
                            f.name()
                        ));
                        break 'iterations;
                    }
                }
                solver.iterate(&qp);
            }
            checked += 1;
            both += usize::from(factorizations.len() == 2);
            ill_conditioned += usize::from(ill);
        }
    }
    eprintln!(
        "dense KKT: {checked} random specs checked ({both} with both factorisations, {ill_conditioned} ill-conditioned: equal to their conditioning, solved to rounding), {too_large} larger than {DENSE_KKT_MAX} skipped"
    );
    assert!(checked > 0, "no random spec was small enough to check");
    assert!(
        failures.is_empty(),
        "{} failures (reproduce with fastmpc_tests::random_spec::random_spec(seed, family)):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// A full weight of rank 1 on two states with no row (found by the random
/// specs: a full `cost.q` of rank 3 on 5 states): Phi is singular, though
/// its symbolic pivot `2 q11 - (2 q01)^2 / (2 q00)` rounds to +1.1e-16
/// rather than 0. Explicit Schur is refused with the reason; auto takes
/// Riccati, whose Newton step equals the dense LU solve.
#[test]
fn a_rank_deficient_weight_on_states_without_rows_refuses_schur() {
    let spec = |f: &str| {
        format!(
            r#"
name = "rank1"
horizon = 5
[model]
kind = "discrete"
a = [[1.0, 0.1], [0.0, 1.0]]
b = [[0.0], [0.1]]
[cost]
q = [[0.09, 0.21], [0.21, 0.49]]
r = [1.0]
[[boxes]]
on = "u1"
lower = -1.0
upper = 1.0
[solver]
factorization = "{f}"
"#
        )
    };
    let schur = pipeline::parse(&spec("schur"), "rank1.toml", Options::default());
    let error = schur
        .expect_err("Phi is singular: Schur must be refused")
        .to_string();
    assert!(
        error.contains("rank1.toml")
            && error.contains("Schur complement does not apply")
            && error.contains("rank-deficient")
            && !error.contains("no cost"),
        "{error}"
    );
    let auto =
        pipeline::parse(&spec("auto"), "rank1.toml", Options::default()).expect("Riccati applies");
    assert_eq!(auto.program.factorization, Factorization::Riccati);
    let problem = auto.problem;
    let mut params = fastmpc_codegen::Params::zeros(&problem);
    params.x0[0] = 0.4;
    params.x0[1] = -0.2;
    let qp = StructuredQp::new(&problem, &params);
    let flat_qp = export_qp(&problem, &params);
    let mut solver = ReferenceSolver::new(&problem);
    solver.start(&params);
    let mut ill = false;
    for iteration in 0..3 {
        if let Some(e) = step_against_dense(&solver, &qp, &flat_qp, &mut ill) {
            panic!("iteration {iteration}: {e}");
        }
        solver.iterate(&qp);
    }
}
