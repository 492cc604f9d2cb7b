//! Golden tests: the reference Fast MPC solver against Clarabel on the flat
//! QP, and its Newton step against a dense KKT solve (issue "Foundation",
//! "Golden tests against Clarabel", items 1-4).

use fastmpc_codegen::instance::clarabel_qp::SolverStatus;
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::instance::target::target_state;
use fastmpc_codegen::reference::{
    CONVERGE_KAPPA_START, ReferenceSolver, converge, convergence_settings,
};
use fastmpc_codegen::{Params, StructuredQp};
use fastmpc_tests::{
    clarabel_solve, dense_newton_step, hard_version, load_model, outside_start, random_params,
    reference_point, scaled_distance, seeded, terminal_error,
};
use nalgebra::DVector;
use std::time::Instant;

/// Random instances per shipped model.
const INSTANCES: u64 = 200;
/// Instances per model when the long studies are off (`FASTMPC_FULL_TESTS`).
const SHORT_INSTANCES: u64 = 50;

/// The instances per model: all with FASTMPC_FULL_TESTS=1, else a quarter.
fn instances() -> u64 {
    static FULL: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let full = *FULL.get_or_init(|| {
        fastmpc_tests::full_tests(
            "golden",
            &format!("{SHORT_INSTANCES} of {INSTANCES} Clarabel instances per model"),
        )
    });
    if full { INSTANCES } else { SHORT_INSTANCES }
}
/// Where the continuation drives kappa to before comparing points.
const KAPPA_FINAL: f64 = 1e-8;

/// A different seed stream per model.
fn seed_of(name: &str, i: u64) -> u64 {
    name.bytes()
        .fold(i, |h, b| h.wrapping_mul(31).wrapping_add(b as u64))
}

/// Items 1 and 4 for one model: the barrier solution at the spec's kappa is
/// within `kappa * p` above Clarabel's optimum; with kappa driven to 1e-8 the
/// point matches Clarabel's; terminal equalities hold at convergence.
fn golden(name: &str) {
    let problem = load_model(name);
    let kappa = problem.settings.kappa;
    let p = problem.barrier_terms() as f64;
    let (mut worst_gap, mut worst_distance) = (f64::NEG_INFINITY, 0.0f64);
    let (mut newton, mut clarabel_time, mut reference_time) = (0, 0.0, 0.0);
    let mut infeasible = 0;
    let instances = instances();
    for i in 0..instances {
        let seed = seed_of(name, i);
        let params = random_params(&problem, &mut seeded(seed));
        let flat = export_qp(&problem, &params);
        let clock = Instant::now();
        let clarabel = clarabel_solve(&flat);
        clarabel_time += clock.elapsed().as_secs_f64();

        let clock = Instant::now();
        let qp = StructuredQp::new(&problem, &params);
        let mut solver = ReferenceSolver::with_settings(&problem, convergence_settings(&problem));
        solver.set_kappa(CONVERGE_KAPPA_START);
        solver.start(&params);
        if clarabel.status == SolverStatus::PrimalInfeasible && problem.row_counts().1 == 0 {
            // A model with hard rows only (the quadrotor's |x| <= 5) can get
            // a start no input sequence keeps inside them; with no interior
            // the barrier method must not claim to have converged.
            assert!(
                !solver.continuation(&qp, CONVERGE_KAPPA_START, kappa),
                "{name} seed {seed}: the reference settled on a QP Clarabel finds infeasible"
            );
            infeasible += 1;
            continue;
        }
        assert!(
            clarabel.solved(),
            "{name} seed {seed}: Clarabel {:?}",
            clarabel.status
        );
        assert!(
            solver.continuation(&qp, CONVERGE_KAPPA_START, kappa),
            "{name} seed {seed}: no convergence down to kappa {kappa}: {:?}",
            solver.status(&qp)
        );
        let j = flat.objective_at(solver.z(), solver.slacks());
        let tolerance = 1e-6 * (1.0 + j.abs());
        let gap = j - clarabel.objective;
        assert!(
            gap >= -tolerance && gap <= kappa * p + tolerance,
            "{name} seed {seed}: J - J* = {gap:e}, bound kappa p = {}",
            kappa * p
        );
        worst_gap = worst_gap.max(gap / (kappa * p));
        let terminal = terminal_error(&problem, &solver);
        assert!(
            terminal <= 1e-8,
            "{name} seed {seed}: terminal error {terminal:e}"
        );

        assert!(
            solver.continuation(&qp, kappa, KAPPA_FINAL),
            "{name} seed {seed}: no convergence down to kappa {KAPPA_FINAL:e}: {:?}",
            solver.status(&qp)
        );
        reference_time += clock.elapsed().as_secs_f64();
        newton += solver.status(&qp).iterations;
        let x = reference_point(&solver);
        let distance = scaled_distance(&x, &clarabel.x);
        assert!(
            distance <= 1e-4,
            "{name} seed {seed}: max |x - x*| = {distance:e}"
        );
        worst_distance = worst_distance.max(distance);
        let j_final = flat.objective(&x);
        let gap_final = j_final - clarabel.objective;
        assert!(
            gap_final.abs() <= KAPPA_FINAL * p + 1e-6 * (1.0 + j_final.abs()),
            "{name} seed {seed}: J - J* = {gap_final:e} at kappa {KAPPA_FINAL:e}"
        );
        let terminal = terminal_error(&problem, &solver);
        assert!(
            terminal <= 1e-8,
            "{name} seed {seed}: terminal error {terminal:e}"
        );
    }
    // The random starts are meant to be feasible: a few may not be.
    assert!(
        infeasible * 20 <= instances,
        "{name}: {infeasible} of {instances} instances infeasible"
    );
    eprintln!(
        "{name}: {instances} instances ({infeasible} infeasible), worst (J - J*) / (kappa p) = {worst_gap:.3e}, \
         worst scaled |x - x*| = {worst_distance:.3e}; Clarabel {clarabel_time:.2} s, \
         reference {reference_time:.2} s, {newton} Newton iterations"
    );
}

#[test]
fn reference_matches_clarabel_ardrone_axis() {
    golden("ardrone_axis");
}

#[test]
fn reference_matches_clarabel_ardrone_planar() {
    golden("ardrone_planar");
}

#[test]
fn reference_matches_clarabel_masses() {
    golden("masses");
}

/// The quadrotor at T = 10 (its T = 20 variant differs only in the horizon;
/// `newton_step_matches_dense_kkt` runs both).
#[test]
fn reference_matches_clarabel_crazyflie() {
    golden("crazyflie");
}

/// Item 2: one Newton step (structured: Phi and Y blocks, soft slacks
/// eliminated) equals the dense KKT solve of the explicit-slack problem.
#[test]
fn newton_step_matches_dense_kkt() {
    for name in fastmpc_tests::MODELS {
        let problem = load_model(name);
        for i in 0..4 {
            let seed = seed_of(name, 1000 + i);
            let params = random_params(&problem, &mut seeded(seed));
            let flat = export_qp(&problem, &params);
            let qp = StructuredQp::new(&problem, &params);
            let mut solver = ReferenceSolver::new(&problem);
            solver.start(&params);
            // At the start (nu = 0, dynamics infeasible when warm) and after
            // some iterations (nu non-zero).
            for iteration in 0..3 {
                let (dz, ds, dnu) = solver.newton_step(&qp);
                let (dx_dense, dnu_dense) = dense_newton_step(
                    &flat,
                    &reference_point(&solver),
                    solver.nu().as_slice(),
                    solver.kappa(),
                )
                .expect("the KKT matrix is non-singular");
                let dx: Vec<f64> = dz.iter().chain(ds.iter()).copied().collect();
                let scale = 1.0 + dx_dense.amax();
                let dx_error = DVector::from_vec(dx) - &dx_dense;
                assert!(
                    dx_error.amax() <= 1e-9 * scale,
                    "{name} seed {seed} iteration {iteration}: |dx - dense| = {:e} (scale {scale:e})",
                    dx_error.amax()
                );
                let nu_scale = 1.0 + dnu_dense.amax();
                let dnu_error = (&dnu - &dnu_dense).amax();
                assert!(
                    dnu_error <= 1e-9 * nu_scale,
                    "{name} seed {seed} iteration {iteration}: |dnu - dense| = {dnu_error:e} (scale {nu_scale:e})"
                );
                solver.iterate(&qp);
            }
        }
    }
}

/// Item 3: soft rows keep an instance solvable whose hard version is
/// infeasible; the result is finite and matches Clarabel on the explicit-slack QP.
#[test]
fn soft_rows_absorb_an_infeasible_start() {
    for name in ["ardrone_axis", "ardrone_planar"] {
        let problem = load_model(name);
        for i in 0..10 {
            let seed = seed_of(name, 2000 + i);
            let params = outside_start(&problem, seed);
            let flat = export_qp(&problem, &params);
            let hard = clarabel_solve(&hard_version(&flat));
            assert!(
                matches!(
                    hard.status,
                    SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
                ),
                "{name} seed {seed}: the hard version should be infeasible, Clarabel says {:?}",
                hard.status
            );

            // The embedded path: a few Newton iterations from the start.
            let mut solver = ReferenceSolver::new(&problem);
            let status = solver.solve(&params);
            let values = solver
                .z()
                .iter()
                .chain(solver.slacks().iter())
                .chain(solver.nu().iter());
            assert!(
                status.finite && values.into_iter().all(|v| v.is_finite()),
                "{name} seed {seed}: {status:?}"
            );
            assert!(
                solver.slacks().amax() > 0.5,
                "{name} seed {seed}: the soft rows are violated"
            );

            let soft = clarabel_solve(&flat);
            assert!(
                soft.solved(),
                "{name} seed {seed}: Clarabel {:?}",
                soft.status
            );
            let converged = converge(&problem, &params, KAPPA_FINAL);
            assert!(
                converged.converged,
                "{name} seed {seed}: {:?}",
                converged.status
            );
            let x = reference_point(&converged.solver);
            let distance = scaled_distance(&x, &soft.x);
            assert!(
                distance <= 1e-4,
                "{name} seed {seed}: max |x - x*| = {distance:e}"
            );
            let j = flat.objective(&x);
            assert!(
                (j - soft.objective).abs() <= 1e-6 * (1.0 + j.abs()),
                "{name} seed {seed}: J = {j}, J* = {}",
                soft.objective
            );
        }
    }
}

/// Item 4 on its own: the terminal equalities of the AR.Drone models hold to
/// 1e-8 at convergence (also checked for every golden instance above).
#[test]
fn terminal_equalities_hold_at_convergence() {
    for name in ["ardrone_axis", "ardrone_planar"] {
        let problem = load_model(name);
        assert!(!problem.terminal.is_empty(), "{name} has terminal rows");
        for i in 0..10 {
            let seed = seed_of(name, 3000 + i);
            let params = random_params(&problem, &mut seeded(seed));
            let converged = converge(&problem, &params, problem.settings.kappa);
            assert!(
                converged.converged,
                "{name} seed {seed}: {:?}",
                converged.status
            );
            let error = terminal_error(&problem, &converged.solver);
            assert!(
                error <= 1e-8,
                "{name} seed {seed}: terminal error {error:e}"
            );
        }
    }
}

/// Issue 13 item 10, the instance a new user tried: the axis model, v just
/// inside its soft bound, setpoint 1 through eq. 10, p bounds +-2, a cold
/// start and the continuation from kappa 0.01 to 1e-8. Its first rounds
/// meet capped (fraction-to-the-boundary) line searches; the continuation
/// used to stop there and report success at primal residual 0.46 and dual
/// residual 1.0e3. It must instead reach Clarabel's optimum (about -12.204277).
#[test]
fn continuation_from_a_cold_start_reaches_clarabels_optimum() {
    let problem = load_model("ardrone_axis");
    let mut params = Params::zeros(&problem);
    params.x0 = DVector::from_vec(vec![0.178074, 0.499333, 0.004174, 0.060854]);
    let setpoint = DVector::from_element(1, 1.0);
    params.target = target_state(&problem, &setpoint, &params.w);
    params.bounds = vec![-2.0, 2.0];
    let flat = export_qp(&problem, &params);
    let clarabel = clarabel_solve(&flat);
    assert!(clarabel.solved(), "Clarabel {:?}", clarabel.status);
    assert!(
        (clarabel.objective + 12.204277).abs() < 1e-4,
        "the issue's instance: Clarabel's optimum is {}",
        clarabel.objective
    );

    let qp = StructuredQp::new(&problem, &params);
    let mut solver = ReferenceSolver::new(&problem);
    solver.reset();
    solver.start(&params);
    let settled = solver.continuation(&qp, 0.01, KAPPA_FINAL);
    let j = flat.objective_at(solver.z(), solver.slacks());
    let status = solver.status(&qp);
    assert!(
        settled,
        "the continuation did not settle: J = {j}, {status:?}"
    );
    assert!(
        (j - clarabel.objective).abs() <= 1e-6 * (1.0 + j.abs()),
        "settled at J = {j}, Clarabel's optimum J* = {}: {status:?}",
        clarabel.objective
    );
    let distance = scaled_distance(&reference_point(&solver), &clarabel.x);
    assert!(distance <= 1e-4, "max |x - x*| = {distance:e}");
}
