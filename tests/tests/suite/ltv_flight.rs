//! Linear time-varying MPC of the nonlinear quadrotor (issue 20, item 5):
//! the model's linearisation at hover against the shipped hover model, and
//! the two flights (large attitude, figure eight) against their bounds.

// Matrix comparisons read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use fastmpc_control::quadrotor::{NU, NX, Quadrotor};
use fastmpc_generated::crazyflie_ltv;

/// The nonlinear model's discrete Jacobians at hover (no drag) reproduce
/// `crazyflie_ltv.toml`'s nominal A and B (TinyMPC's hover linearisation,
/// an independent reference): every entry within 2e-4 of itself, or of
/// 1e-3 where it is smaller. The file writes 7 decimals (a rounding of at
/// most 5e-8, 5e-5 of the 1e-3 floor); the bound is four times that.
#[test]
fn hover_linearisation_reproduces_the_shipped_model() {
    let model = Quadrotor::crazyflie(0.0);
    let (a, b) = model.jacobians(&[0.0; NX], &[0.0; NU], 0.05);
    let mut worst: f64 = 0.0;
    for i in 0..NX {
        for j in 0..NX {
            let (got, want) = (a[i][j], crazyflie_ltv::A[i][j]);
            let err = (got - want).abs() / want.abs().max(1e-3);
            worst = worst.max(err);
            assert!(err < 2e-4, "A[{i}][{j}]: {got} against {want}");
        }
        for j in 0..NU {
            let (got, want) = (b[i][j], crazyflie_ltv::B[i][j]);
            let err = (got - want).abs() / want.abs().max(1e-3);
            worst = worst.max(err);
            assert!(err < 2e-4, "B[{i}][{j}]: {got} against {want}");
        }
    }
    eprintln!("worst relative error {worst:e}");
}

use fastmpc::quadrotor::flight::{ModelKind, QuadrotorFlight, fly};
use fastmpc::quadrotor::scenario::{Manoeuvre, QuadrotorScenario};

fn shipped(name: &str) -> QuadrotorScenario {
    let path = format!(
        "{}/../runtime/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    QuadrotorScenario::load(std::path::Path::new(&path)).expect("a shipped scenario")
}

/// Every state finite and every solve's first input usable (`Ok` or
/// `PrimalResidual`, the statuses whose input the controller applies).
fn check_usable(f: &QuadrotorFlight) {
    let s = &f.summary;
    assert!(s.finite, "{:?}: a state is not finite", s.model);
    assert!(
        f.states.iter().flatten().all(|v| v.is_finite()),
        "{:?}: a state is not finite",
        s.model
    );
    let c = &s.status_codes;
    assert_eq!(
        c.ok + c.primal_residual,
        s.steps as u64,
        "{:?}: statuses {}",
        s.model,
        c.brief()
    );
}

/// Position error recomputed from the samples (not the summary's).
fn errors(f: &QuadrotorFlight) -> (f64, f64) {
    let e: Vec<f64> = f
        .states
        .iter()
        .zip(&f.reference)
        .map(|(x, g)| {
            ((x[0] - g[0]).powi(2) + (x[1] - g[1]).powi(2) + (x[2] - g[2]).powi(2)).sqrt()
        })
        .collect();
    let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    (rms, e.iter().copied().fold(0.0, f64::max))
}

/// Released at rest tilted 57 degrees (55 roll, 20 pitch) at hover thrust,
/// the vehicle accelerates at `|g (n - e3)| = 2 g sin(tilt / 2)` (9.4
/// m/s^2) until it is level again; the motors level it in about 0.3 s (six
/// control periods), so no controller that recovers can stay within less
/// than about `a t^2 / 2` = 0.42 m: that is the bound on the largest error.
/// After 4 s it holds the origin within 1 cm. The LTV controller does at
/// least as well as the hover model on the error and on the closed-loop
/// cost.
#[test]
fn large_attitude_ltv_recovers_no_worse_than_lti() {
    let s = shipped("quadrotor_large_attitude");
    let Manoeuvre::LargeAttitude { roll, pitch } = s.manoeuvre else {
        panic!("the shipped large-attitude scenario");
    };
    let start = fastmpc::quadrotor::flight::initial_state(&s, 9.81);
    let tilt = fastmpc_control::quadrotor::tilt(&[start[3], start[4], start[5]]);
    assert!(
        (tilt.cos() - roll.cos() * pitch.cos()).abs() < 1e-12,
        "the start's tilt"
    );
    let acceleration = 2.0 * 9.81 * (tilt / 2.0).sin();
    let bound = 0.5 * acceleration * 0.3f64.powi(2);

    let ltv = fly(&s, ModelKind::Ltv);
    let lti = fly(&s, ModelKind::Lti);
    for f in [&ltv, &lti] {
        check_usable(f);
        eprintln!("{:?}: {:?}", f.summary.model, f.summary);
    }
    let (ltv_rms, ltv_max) = errors(&ltv);
    let (lti_rms, lti_max) = errors(&lti);
    assert!(
        ltv_max < bound,
        "LTV max error {ltv_max} m against {bound} m"
    );
    let last = ltv.states.last().expect("samples");
    assert!(
        (last[0].powi(2) + last[1].powi(2) + last[2].powi(2)).sqrt() < 0.01,
        "LTV does not hold the origin at the end: {last:?}"
    );
    assert!(
        ltv_rms <= lti_rms,
        "RMS error: LTV {ltv_rms} against LTI {lti_rms}"
    );
    assert!(
        ltv_max <= lti_max,
        "max error: LTV {ltv_max} against LTI {lti_max}"
    );
    assert!(
        ltv.summary.closed_loop_cost <= lti.summary.closed_loop_cost,
        "closed-loop cost: LTV {} against LTI {}",
        ltv.summary.closed_loop_cost,
        lti.summary.closed_loop_cost
    );
}

/// The figure eight of half width 1 m in 3 s (up to 8.8 m/s^2, 43 degrees
/// of tilt) with a reference per stage. A tracker that lags its reference
/// by two control periods (the period the input is held, and the one the
/// attitude takes to follow) is off by the distance the reference covers
/// in them, at most `|v|max 2 dt` = 0.30 m at the eight's top speed
/// (`size w sqrt 2`): the bound on the largest error, half of it on the
/// RMS. The LTV controller, which knows the tilted thrust, beats the hover
/// model here on the error and the closed-loop cost.
#[test]
fn figure_eight_ltv_tracks_within_its_bound() {
    let s = shipped("quadrotor_figure_eight");
    let Manoeuvre::FigureEight { size_m, period_s } = s.manoeuvre else {
        panic!("the shipped figure-eight scenario");
    };
    let w = 2.0 * std::f64::consts::PI / period_s;
    let top_speed = size_m * w * 2f64.sqrt();
    let max_bound = top_speed * 2.0 * fastmpc::quadrotor::flight::DT;
    let ltv = fly(&s, ModelKind::Ltv);
    let lti = fly(&s, ModelKind::Lti);
    for f in [&ltv, &lti] {
        check_usable(f);
        eprintln!("{:?}: {:?}", f.summary.model, f.summary);
    }
    // The reference is the eight: its top speed from the samples.
    let sampled_speed = ltv
        .reference
        .iter()
        .map(|g| (g[6] * g[6] + g[7] * g[7]).sqrt())
        .fold(0.0, f64::max);
    assert!((sampled_speed - top_speed).abs() < 1e-9 * top_speed);
    let (ltv_rms, ltv_max) = errors(&ltv);
    let (lti_rms, lti_max) = errors(&lti);
    assert!(
        ltv_max < max_bound,
        "LTV max error {ltv_max} m against {max_bound} m"
    );
    assert!(
        ltv_rms < max_bound / 2.0,
        "LTV RMS error {ltv_rms} m against {} m",
        max_bound / 2.0
    );
    assert!(
        ltv_rms < lti_rms,
        "RMS error: LTV {ltv_rms} against LTI {lti_rms}"
    );
    assert!(
        ltv_max < lti_max,
        "max error: LTV {ltv_max} against LTI {lti_max}"
    );
    assert!(ltv.summary.closed_loop_cost < lti.summary.closed_loop_cost);
}

/// Bad quadrotor scenarios are refused with the file and the field.
#[test]
fn bad_quadrotor_scenarios_name_the_field() {
    let good = include_str!("../../../runtime/scenarios/quadrotor_figure_eight.toml");
    let cases = [
        (
            "manoeuvre = \"figure_eight\"",
            "manoeuvre = \"loop\"",
            "manoeuvre",
        ),
        ("period_s = 3.0", "period_s = 0.2", "period_s"),
        ("size_m = 1.0", "size_m = -1.0", "size_m"),
        ("size_m = 1.0", "roll_deg = 10.0", "roll_deg"),
        ("drag_per_s = 0.1", "drag_per_s = nan", "drag_per_s"),
        ("duration_s = 6.0", "duration_s = 6.0\nspeed = 2.0", "speed"),
        ("name = \"figure_eight\"", "", "name"),
    ];
    for (from, to, field) in cases {
        assert!(good.contains(from), "{from}");
        let text = good.replace(from, to);
        let e = QuadrotorScenario::parse(&text, "eight.toml").expect_err(to);
        assert_eq!(e.file, "eight.toml");
        assert_eq!(e.field, field, "{to}: {e}");
        let shown = e.to_string();
        assert!(
            shown.starts_with("eight.toml") && shown.contains(&format!("`{field}`")),
            "{shown}"
        );
    }
    let wrong = good.replace("vehicle = \"quadrotor\"", "vehicle = \"plane\"");
    let e =
        fastmpc::quadrotor::scenario::is_quadrotor(&wrong, "eight.toml").expect_err("a vehicle");
    assert_eq!(e.field, "vehicle");
    assert!(!fastmpc::quadrotor::scenario::is_quadrotor("name = \"x\"", "a.toml").unwrap());
    assert!(fastmpc::quadrotor::scenario::is_quadrotor(good, "a.toml").unwrap());
}

/// The model and the linearisation (control crate: never panics) on states
/// and plans that are not finite or absurdly large: no panic, and what
/// cannot be finite is not (NaN in, NaN out, which the flight checks).
#[test]
fn model_and_linearisation_never_panic() {
    use fastmpc_control::rti::{Linearisation, Pattern, linearise};
    let model = Quadrotor::crazyflie(0.1);
    let pattern = Pattern {
        a: [[true; NX]; NX],
        b: [[true; NU]; NX],
    };
    let mut lin = Box::new(Linearisation::<10>::zeroed());
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, -1e300] {
        for i in 0..NX {
            let mut x = [0.0; NX];
            x[i] = bad;
            let next = model.step(&x, &[0.0; NU], 0.05);
            if bad.is_nan() {
                assert!(next.iter().any(|v| v.is_nan()), "NaN in state {i} vanished");
            }
            linearise(&model, 0.05, &x, &[[0.0; NU]; 10], &pattern, &mut lin);
        }
        let plan = [[bad; NU]; 10];
        linearise(&model, 0.05, &[0.0; NX], &plan, &pattern, &mut lin);
        let u = model.saturate(&[bad; NU]);
        let (lo, hi) = model.input_limits();
        assert!(u.iter().all(|v| v.is_nan() || (lo..=hi).contains(v)));
    }
    let mut odd = model;
    odd.substeps = 0; // clamped to one substep, not a division by zero
    assert!(
        odd.step(&[0.0; NX], &[0.0; NU], 0.05)
            .iter()
            .all(|v| v.is_finite())
    );
}
