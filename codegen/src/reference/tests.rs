use super::*;
use crate::test_models::model;

fn axis_params(p: &Problem) -> Params {
    let mut params = Params::zeros(p);
    params.x0[1] = 0.3; // moving
    params.target[0] = 1.0; // away from the setpoint
    params.bounds = vec![-0.5, 0.5];
    params
}

#[test]
fn cold_start_rolls_the_states_on_from_x0() {
    let p = model("ardrone_axis");
    let mut params = axis_params(&p);
    params.w[0] = 0.001;
    let mut solver = ReferenceSolver::new(&p);
    solver.start(&params);
    let mut x = params.x0.clone();
    for (k, xk) in solver.states().iter().enumerate() {
        x = &p.model.a * &x + &params.w;
        assert!((xk - &x).amax() < 1e-15, "stage {}", k + 1);
    }
    assert!(solver.inputs().iter().all(|u| u.amax() == 0.0));
    assert!(solver.nu().amax() == 0.0);
}

#[test]
fn warm_start_shifts_by_one_stage() {
    let p = model("ardrone_axis");
    let params = axis_params(&p);
    let mut solver = ReferenceSolver::new(&p);
    let status = solver.solve(&params);
    assert!(status.finite);
    let (xs, us, nu) = (solver.states(), solver.inputs(), solver.nu().clone());
    solver.start(&params);
    let t = p.horizon;
    let (xs2, us2) = (solver.states(), solver.inputs());
    for k in 0..t - 1 {
        // Shifted, then pulled inside (|u| <= 0.37 may clip) — compare
        // the p, v, a states, which have no hard box.
        assert_eq!(us2[k], us[k + 1]);
        assert_eq!(xs2[k].rows(0, 3), xs[k + 1].rows(0, 3));
    }
    assert_eq!(us2[t - 1].amax(), 0.0);
    let rolled = &p.model.a * &xs[t - 1] + &params.w;
    assert_eq!(xs2[t - 1].rows(0, 3), rolled.rows(0, 3));
    let nx = p.nx();
    assert_eq!(solver.nu().rows(0, nx * (t - 1)), nu.rows(nx, nx * (t - 1)));
    assert_eq!(
        solver.nu().rows(nx * (t - 1), nx),
        nu.rows(nx * (t - 1), nx)
    );
}

#[test]
fn start_pulls_hard_boxes_inside_and_raises_slacks() {
    let p = model("ardrone_axis");
    let mut params = axis_params(&p);
    params.x0[3] = 0.37; // the input state on its hard bound
    params.x0[1] = 0.9; // velocity beyond its soft bound
    let mut solver = ReferenceSolver::new(&p);
    solver.start(&params);
    let qp = StructuredQp::new(&p, &params);
    for x in solver.states() {
        // 0.37 clipped to 0.37 - 0.01 * 0.74.
        assert!((x[3] - (0.37 - 0.0074)).abs() < 1e-15, "{x}");
    }
    assert!(solver.strictly_feasible(&qp, solver.z(), solver.slacks()));
    assert!(solver.slacks().iter().all(|&s| s >= SLACK_MARGIN));
    assert!(
        solver.slacks().iter().any(|&s| s > 0.1),
        "v violation raised"
    );
}

#[test]
fn iterations_stay_strictly_feasible_and_reduce_the_residual() {
    for name in ["ardrone_axis", "ardrone_planar", "masses"] {
        let p = model(name);
        let mut params = Params::zeros(&p);
        params.x0[0] = 1.0;
        let qp = StructuredQp::new(&p, &params);
        let mut solver = ReferenceSolver::new(&p);
        solver.start(&params);
        let r0 = solver.residuals(&qp).norm();
        for _ in 0..p.settings.iterations {
            let info = solver.iterate(&qp);
            assert!(info.factored && info.step > 0.0, "{name}: {info:?}");
            assert!(solver.strictly_feasible(&qp, solver.z(), solver.slacks()));
        }
        let status = solver.status(&qp);
        assert!(status.is_good(), "{name}: {status:?}");
        assert!(status.residual() < 0.1 * r0, "{name}: {status:?} from {r0}");
    }
}

#[test]
fn carried_residual_is_the_residual_at_the_point() {
    for name in ["ardrone_axis", "ardrone_planar", "masses"] {
        let p = model(name);
        let mut params = Params::zeros(&p);
        params.x0[0] = 0.3;
        params.bounds.iter_mut().enumerate().for_each(|(i, b)| {
            *b = if i % 2 == 0 { -1.0 } else { 1.0 };
        });
        let qp = StructuredQp::new(&p, &params);
        let mut solver = ReferenceSolver::new(&p);
        solver.start(&params);
        for it in 0..8 {
            solver.iterate(&qp);
            let carried = solver.status(&qp);
            let formed = solver.residuals(&qp);
            let scale = 1.0 + formed.norm();
            assert!(
                (carried.primal_residual - formed.primal_norm()).abs() <= 1e-9 * scale
                    && (carried.dual_residual - formed.dual_norm()).abs() <= 1e-9 * scale,
                "{name} iteration {it}: carried {carried:?}, formed {} {}",
                formed.primal_norm(),
                formed.dual_norm()
            );
        }
    }
}

/// Issue 13 item 10, as a new user tried it: the axis model with v just
/// inside its soft bound, setpoint 1 through eq. 10, p bounds +-2, from a
/// cold start. The continuation met capped line searches (fraction to the
/// boundary) and reported success at primal residual 0.46 and dual
/// residual 1.0e3. Success means the tolerance or the round-off floor.
#[test]
fn continuation_settles_only_at_the_tolerance_or_the_round_off_floor() {
    let p = model("ardrone_axis");
    let mut params = Params::zeros(&p);
    params.x0 = DVector::from_vec(vec![0.178074, 0.499333, 0.004174, 0.060854]);
    let setpoint = DVector::from_element(1, 1.0);
    params.target = crate::instance::target::target_state(&p, &setpoint, &params.w);
    params.bounds = vec![-2.0, 2.0];
    let qp = StructuredQp::new(&p, &params);
    let mut solver = ReferenceSolver::new(&p);
    solver.reset();
    solver.start(&params);
    let settled = solver.continuation(&qp, 0.01, 1e-8);
    let residual = solver.residuals(&qp).norm();
    let goal = CONVERGE_TOLERANCE.max(10.0 * solver.residual_floor(&qp));
    let status = solver.status(&qp);
    assert!(
        !settled || residual <= goal,
        "reported settled at residual {residual:.3e} (goal {goal:.3e}): {status:?}"
    );
    assert!(
        settled,
        "did not settle: residual {residual:.3e}, goal {goal:.3e}"
    );
}

#[test]
fn converged_point_is_central() {
    let p = model("ardrone_axis");
    let params = axis_params(&p);
    let c = converge(&p, &params, p.settings.kappa);
    assert!(c.converged, "{:?}", c.status);
    assert!(c.status.residual() <= 1e-8, "{:?}", c.status);
    assert_eq!(
        c.status.gap_bound,
        p.settings.kappa * p.barrier_terms() as f64
    );
}
