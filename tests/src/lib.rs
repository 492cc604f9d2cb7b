//! Cross-crate tests live in `tests/tests/suite/` (one test binary); this library holds their shared
//! helpers: the shipped models, seeded random instances, Clarabel on the flat
//! QP, a dense Newton step to check the structured one against, and seeded
//! random specs ([`random_spec`]).

pub mod random_spec;

pub mod c;

pub mod rust_harness;

/// Shipped models generated with every dense block on loop kernels
/// (`Kernels::Always`, tests/build.rs), under their name with `_kernels`.
pub mod kernel_models {
    include!(concat!(env!("OUT_DIR"), "/ardrone_planar_kernels.rs"));
}

use std::path::PathBuf;

use fastmpc_codegen::instance::clarabel_qp::clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder,
};
use fastmpc_codegen::instance::export::{FlatQp, INFINITE_BOUND};
use fastmpc_codegen::instance::params::PolytopeStage;
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::spec::problem::{ModelMatrix, Value, Var};
use fastmpc_codegen::{Params, Problem};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The environment variable that runs the long studies: `.ci/run` sets it
/// to 1, so CI runs everything; without it `cargo test --workspace
/// --release` leaves them out (or runs them shortened) and says so.
pub const FULL_TESTS: &str = "FASTMPC_FULL_TESTS";

/// Whether the long study `what` runs in full (`FASTMPC_FULL_TESTS=1`).
/// When not, says on stderr, past the test harness's capture so that it
/// shows in `cargo test`'s output, that `what` is skipped or shortened and
/// how (`instead`, e.g. "skipped" or "60 of 500 instances").
pub fn full_tests(what: &str, instead: &str) -> bool {
    let full = std::env::var(FULL_TESTS).is_ok_and(|v| v == "1");
    if !full {
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "{what}: {instead}, a long study ({FULL_TESTS}=1 runs it in full, as .ci/run does)"
        );
    }
    full
}

/// Whether the firmware studies run (with [`FULL_TESTS`]=1; said once): the
/// Cortex-M4F and STM32F405 builds and their runs under qemu-system-arm
/// (`m4f`, `stm32f405`, `c_cross`'s Cortex-M4F build). They build every
/// generated solver for the chip and emulate it: on a fresh 2-core machine
/// about four of the test command's minutes, so the command leaves them to
/// CI, which sets the variable.
pub fn firmware_studies() -> bool {
    static FULL: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FULL.get_or_init(|| {
        full_tests(
            "m4f, stm32f405 and c_cross's Cortex-M4F build",
            "skipped (the firmware builds and their emulated runs)",
        )
    })
}

/// The models shipped in `generated/models/` (`shipped_models` checks the list).
pub const MODELS: [&str; 7] = [
    "ardrone_axis",
    "ardrone_planar",
    "axis_track",
    "crazyflie",
    "crazyflie_ltv",
    "crazyflie_t20",
    "masses",
];

/// The shipped models whose code differs in kind: all but `crazyflie_t20`,
/// which is `crazyflie`'s code at another horizon. The cross-target and
/// Cortex-M4F tests build these (a Crazyflie solver is about a minute of
/// cross-compiler time per build), as the sanitizer runs do.
pub const CROSS_MODELS: [&str; 6] = [
    "ardrone_axis",
    "ardrone_planar",
    "axis_track",
    "crazyflie",
    "crazyflie_ltv",
    "masses",
];

/// `generated/models/` of this workspace.
pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated/models")
}

/// The spec file of a shipped model.
pub fn model_path(name: &str) -> PathBuf {
    models_dir().join(format!("{name}.toml"))
}

/// Load a shipped model as every doorway accepts it (validated and
/// described, so `solver.factorization = "auto"` is resolved to the one the
/// generated solver uses); panics with the error (a test failure).
pub fn load_model(name: &str) -> Problem {
    fastmpc_codegen::pipeline::load_problem(model_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// A seeded generator, the same on every machine.
pub fn seeded(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// How a state is bounded in the spec (by its fixed-rhs single-term rows).
#[derive(Debug, Clone, Copy, PartialEq)]
enum StateBox {
    /// Hard `[l, u]` with fixed numbers.
    Hard(f64, f64),
    /// Soft `[l, u]` with fixed numbers.
    Soft(f64, f64),
    /// Neither (unbounded, or bounded at run time).
    Free,
}

fn state_box(problem: &Problem, state: usize) -> StateBox {
    let (mut lo, mut hi, mut soft) = (f64::NEG_INFINITY, f64::INFINITY, false);
    for row in &problem.rows {
        if let ([(Var::State(i), Value::Fixed(c))], Value::Fixed(rhs)) =
            (row.terms.as_slice(), row.rhs)
            && *i == state
        {
            if *c > 0.0 {
                hi = hi.min(rhs / c);
            } else {
                lo = lo.max(rhs / c);
            }
            soft |= row.soft.is_some();
        }
    }
    match (lo.is_finite() && hi.is_finite(), soft) {
        (true, false) => StateBox::Hard(lo, hi),
        (true, true) => StateBox::Soft(lo, hi),
        _ => StateBox::Free,
    }
}

/// Whether state `i` is a remembered input of the input-rate form.
fn is_input_state(problem: &Problem, i: usize) -> bool {
    if !problem.input_rate {
        return false;
    }
    let per_axis = problem.nx() / problem.axes;
    let inputs_per_axis = problem.nu() / problem.axes;
    i % per_axis >= per_axis - inputs_per_axis
}

/// A random instance whose start is inside the hard rows (for every shipped
/// model and every [`random_spec`]; feasible for the shipped models), with
/// the soft rows often violated and constraints often active:
/// - x0: inside 20 % of a hard state box around its centre (80 % of the box
///   for a remembered input), within 1.5 times a soft box, else in [-1, 1];
/// - w: up to 0.01 on each plant state (zero on remembered inputs);
/// - target (tracking problems): eq. 10 for a setpoint up to 2 away from C x0;
/// - run-time bounds: a band of half-width 0.1..1.5 around x0 + [-1, 1]
///   (around x0 itself, containing it, when the box is hard);
/// - polytopes: `rows` faces with spread-out normals, offsets 0.2..1.5,
///   around a centre near x0 drifting per stage when soft; when hard, around
///   the cold start's x(k) at every stage (the start, which the solvers do not
///   pull inside polytope rows, is then inside them).
pub fn random_params(problem: &Problem, rng: &mut impl Rng) -> Params {
    let (nx, ny) = (problem.nx(), problem.ny());
    let mut params = Params::zeros(problem);
    random_runtime_values(problem, &mut params, rng);
    for i in 0..nx {
        params.x0[i] = match state_box(problem, i) {
            StateBox::Hard(l, u) => {
                let (c, hw) = (0.5 * (l + u), 0.5 * (u - l));
                let share = if is_input_state(problem, i) { 0.8 } else { 0.2 };
                c + share * hw * rng.random_range(-1.0..=1.0)
            }
            StateBox::Soft(l, u) => {
                let (c, hw) = (0.5 * (l + u), 0.5 * (u - l));
                c + 1.5 * hw * rng.random_range(-1.0..=1.0)
            }
            StateBox::Free => rng.random_range(-1.0..=1.0),
        };
        if !is_input_state(problem, i) {
            params.w[i] = 0.01 * rng.random_range(-1.0..=1.0);
        }
    }
    if problem.tracking {
        let out = &problem.model.c * &params.x0;
        let setpoint = DVector::from_fn(ny, |j, _| out[j] + rng.random_range(-2.0..=2.0));
        // eq. 10 with the solve's A (its first step's where time-varying).
        use fastmpc_codegen::instance::target::{target_matrix_with, target_state_with};
        let a0 = params.model_matrix(problem, ModelMatrix::A, 0);
        params.target = target_state_with(&target_matrix_with(problem, &a0), &setpoint, &params.w);
        if problem.runtime.per_stage_reference {
            // A reference moving away from the target along a random direction.
            let drift = DVector::from_fn(nx, |_, _| 0.1 * rng.random_range(-1.0..=1.0));
            params.targets = (1..=problem.horizon)
                .map(|k| &params.target + &drift * (k as f64 / problem.horizon as f64))
                .collect();
        }
    }

    let value_of = |params: &Params, var: Var| match var {
        Var::State(i) => params.x0[i],
        Var::Input(_) => 0.0,
    };
    // One band per variable: its lower and upper slots share it, soft and
    // hard alike, so the band is a hard one's (around the variable's value,
    // which it contains) when any run-time box on the variable is hard.
    let hard_slot = |slot: usize| {
        problem
            .rows
            .iter()
            .any(|r| r.soft.is_none() && matches!(r.rhs, Value::Bound { slot: b, .. } if b == slot))
    };
    let mut bands: Vec<(Var, f64, f64)> = Vec::new();
    for (slot, s) in problem.bound_slots.iter().enumerate() {
        let hard = problem
            .bound_slots
            .iter()
            .enumerate()
            .any(|(other, o)| o.var == s.var && hard_slot(other));
        let (centre, hw) = match bands.iter().find(|b| b.0 == s.var) {
            Some(&(_, c, hw)) => (c, hw),
            None => {
                let hw = rng.random_range(0.1..=1.5);
                let x = value_of(&params, s.var);
                let c = if hard {
                    x + 0.5 * hw * rng.random_range(-1.0..=1.0)
                } else {
                    x + rng.random_range(-1.0..=1.0)
                };
                bands.push((s.var, c, hw));
                (c, hw)
            }
        };
        params.bounds[slot] = if s.upper { centre + hw } else { centre - hw };
    }

    // The cold start (it does not depend on the polytopes): x(1..=T).
    let cold = problem.polytopes.iter().any(|g| g.soft.is_none()).then(|| {
        let mut solver = ReferenceSolver::new(problem);
        solver.start(&params);
        solver.states()
    });
    for (g, group) in problem.polytopes.iter().enumerate() {
        let d = group.states.len();
        let x = DVector::from_fn(d, |j, _| params.x0[group.states[j]]);
        let centre = if group.soft.is_some() {
            x.map(|v| v + rng.random_range(-1.0..=1.0))
        } else {
            x
        };
        let drift = DVector::from_fn(d, |_, _| 0.05 * rng.random_range(-1.0..=1.0));
        let mut a = DMatrix::zeros(group.rows, d);
        for i in 0..group.rows {
            let normal = spread_normal(d, i, group.rows, rng);
            a.row_mut(i).copy_from(&normal.transpose());
        }
        let offsets = DVector::from_fn(group.rows, |_, _| rng.random_range(0.2..=1.5));
        params.polytopes[g] = (1..=problem.horizon)
            .map(|k| {
                let c = match &cold {
                    Some(states) if group.soft.is_none() => {
                        DVector::from_fn(d, |j, _| states[k - 1][group.states[j]])
                    }
                    _ => &centre + &drift * k as f64,
                };
                PolytopeStage {
                    b: DVector::from_fn(group.rows, |i, _| {
                        a.row(i).dot(&c.transpose()) + offsets[i]
                    }),
                    a: a.clone(),
                }
            })
            .collect();
    }
    params
}

/// Issue 20's run-time values (nothing drawn for a spec without them):
/// - `A(k)`, `B(k)`: the nominal ones with each pattern entry moved by up
///   to 20 % (plus 0.05 on a nominal zero the pattern lets in); when
///   time-varying, up to three stages scaled by 1.2 to 1.6 (unstable ones
///   from a model near the unit circle);
/// - `q`, `qf`, `r`: each positive entry times 0.3 to 3 (a zero stays 0).
pub fn random_runtime_values(problem: &Problem, params: &mut Params, rng: &mut impl Rng) {
    let rt = &problem.runtime;
    if rt.model() {
        let unstable: Vec<usize> = if rt.time_varying {
            let count = rng.random_range(0..=3usize.min(problem.horizon));
            (0..count)
                .map(|_| rng.random_range(0..problem.horizon))
                .collect()
        } else {
            Vec::new()
        };
        for (m, nominal) in [
            (ModelMatrix::A, &rt.nominal_a),
            (ModelMatrix::B, &rt.nominal_b),
        ] {
            if !rt.has(m) {
                continue;
            }
            let pattern = rt.pattern(m).to_vec();
            let cols = nominal.ncols();
            let list: Vec<DMatrix<f64>> = (0..rt.model_stages(problem.horizon))
                .map(|k| {
                    let scale = if unstable.contains(&k) {
                        rng.random_range(1.2..=1.6)
                    } else {
                        1.0
                    };
                    DMatrix::from_fn(nominal.nrows(), cols, |i, j| {
                        if !pattern[i * cols + j] {
                            return 0.0;
                        }
                        let v = nominal[(i, j)];
                        let moved = v * (1.0 + 0.2 * rng.random_range(-1.0..=1.0))
                            + if v == 0.0 {
                                0.05 * rng.random_range(-1.0..=1.0)
                            } else {
                                0.0
                            };
                        scale * moved
                    })
                })
                .collect();
            match m {
                ModelMatrix::A => params.a = list,
                ModelMatrix::B => params.b = list,
            }
        }
    }
    // A zero weight is a structural zero: it stays 0.
    let mut scaled = |v: &mut DVector<f64>| {
        for x in v.iter_mut().filter(|x| **x > 0.0) {
            *x *= rng.random_range(0.3..=3.0);
        }
    };
    scaled(&mut params.q);
    scaled(&mut params.r);
    scaled(&mut params.qf);
}

/// A unit normal for face `i` of `rows`: in 2-D at angle 2 pi (i + jitter) / rows,
/// else random directions.
fn spread_normal(d: usize, i: usize, rows: usize, rng: &mut impl Rng) -> DVector<f64> {
    if d == 2 {
        let angle =
            2.0 * std::f64::consts::PI * (i as f64 + rng.random_range(-0.3..=0.3)) / rows as f64;
        return DVector::from_vec(vec![angle.cos(), angle.sin()]);
    }
    loop {
        let v = DVector::from_fn(d, |_, _| rng.random_range(-1.0..=1.0));
        let n = v.norm();
        if n > 0.1 {
            return v / n;
        }
    }
}

pub use fastmpc_codegen::instance::clarabel_qp::ClarabelSolution;

/// Solve `min 1/2 x'Px + q'x, l <= Ax <= u` with Clarabel
/// ([`fastmpc_codegen::instance::clarabel_qp::solve`]) at [`golden_clarabel_settings`]:
/// `l = u` rows go to the zero cone, every finite side to the nonnegative cone
/// (`u - a'x >= 0`, `a'x - l >= 0`); infinite sides (`|bound| >= 1e20`) are left out.
pub fn clarabel_solve(qp: &FlatQp) -> ClarabelSolution {
    fastmpc_codegen::instance::clarabel_qp::solve(qp, golden_clarabel_settings())
        .expect("the flat QP has consistent dimensions")
}

/// Clarabel for the golden tests: quiet, tight tolerances (1e-10 on the gap
/// and feasibility), at most 500 iterations, its other defaults.
pub fn golden_clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(500)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("valid Clarabel settings")
}

/// Clarabel at its own default tolerances (1e-8), quiet, at most 500
/// iterations: the fallback where [`golden_clarabel_settings`] asks for
/// more than it reaches.
pub fn default_clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(500)
        .build()
        .expect("valid Clarabel settings")
}

/// The hard version of a flat QP: every soft row's slack held at zero.
pub fn hard_version(qp: &FlatQp) -> FlatQp {
    let mut hard = qp.clone();
    let first_slack_row = qp.m - qp.n_slack;
    for r in first_slack_row..qp.m {
        hard.u[r] = 0.0;
    }
    hard
}

/// The Newton step of the barrier problem on the flat QP, from the dense
/// KKT system ([`dense_kkt`]) solved by LU with partial pivoting. Returns
/// `(dx, dnu)`, or None when singular.
pub fn dense_newton_step(
    qp: &FlatQp,
    x: &[f64],
    nu: &[f64],
    kappa: f64,
) -> Option<(DVector<f64>, DVector<f64>)> {
    let (kkt, rhs) = dense_kkt(qp, x, nu, kappa);
    let solution = kkt.lu().solve(&rhs)?;
    let n = qp.n;
    Some((
        solution.rows(0, n).into_owned(),
        solution.rows(n, qp.n_eq).into_owned(),
    ))
}

/// The dense KKT system of the barrier problem's Newton step on the flat QP:
/// `[H A_eq'; A_eq 0] [dx; dnu] = -[P x + q + kappa sum +-a_i / t_i + A_eq' nu; A_eq x - b]`,
/// `H = P + kappa sum a_i a_i' / t_i^2`, with `t_i = u_i - a_i'x` for a finite
/// upper side and `a_i'x - l_i` for a finite lower side. The first `n_eq`
/// rows are the equalities. Returns the matrix and the right-hand side.
pub fn dense_kkt(qp: &FlatQp, x: &[f64], nu: &[f64], kappa: f64) -> (DMatrix<f64>, DVector<f64>) {
    let (n, ne) = (qp.n, qp.n_eq);
    // A by rows (the barrier terms are sums over rows).
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); qp.m];
    for (r, c, v) in qp.a.entries() {
        rows[r].push((c, v));
    }
    let mut hessian = DMatrix::zeros(n, n);
    for (r, c, v) in qp.p.entries() {
        hessian[(r, c)] = v;
        hessian[(c, r)] = v;
    }
    let xv = DVector::from_column_slice(x);
    let mut gradient = &hessian * &xv + DVector::from_column_slice(&qp.q);
    for (r, row) in rows.iter().enumerate().skip(ne) {
        let ax: f64 = row.iter().map(|&(c, v)| v * x[c]).sum();
        let mut sides = Vec::new();
        if qp.u[r] < INFINITE_BOUND {
            sides.push((qp.u[r] - ax, 1.0));
        }
        if qp.l[r] > -INFINITE_BOUND {
            sides.push((ax - qp.l[r], -1.0));
        }
        for (t, sign) in sides {
            for &(i, vi) in row {
                gradient[i] += sign * kappa / t * vi;
                for &(j, vj) in row {
                    hessian[(i, j)] += kappa / (t * t) * vi * vj;
                }
            }
        }
    }
    let mut kkt = DMatrix::zeros(n + ne, n + ne);
    kkt.view_mut((0, 0), (n, n)).copy_from(&hessian);
    let mut rhs = DVector::zeros(n + ne);
    rhs.rows_mut(0, n).copy_from(&(-gradient));
    for (r, row) in rows.iter().enumerate().take(ne) {
        let mut ax = 0.0;
        for &(c, v) in row {
            kkt[(n + r, c)] += v;
            kkt[(c, n + r)] += v;
            rhs[c] -= v * nu[r];
            ax += v * x[c];
        }
        rhs[n + r] = -(ax - qp.u[r]);
    }
    (kkt, rhs)
}

/// An instance of a model with soft rows whose start is far outside them.
pub fn outside_start(problem: &Problem, seed: u64) -> Params {
    let mut params = random_params(problem, &mut seeded(seed));
    let nx_axis = problem.nx() / problem.axes;
    for ax in 0..problem.axes {
        let p = ax * nx_axis;
        // 2..3 m away, on either side, and too fast.
        let side = if (seed + ax as u64) & 1 == 0 {
            1.0
        } else {
            -1.0
        };
        params.x0[p] = side * (2.0 + (seed % 10) as f64 / 10.0);
        params.x0[p + 1] = -side * 1.0;
    }
    // Operating bands and polytopes around the origin, well away from x0.
    for (slot, s) in problem.bound_slots.iter().enumerate() {
        params.bounds[slot] = if s.upper { 0.5 } else { -0.5 };
    }
    for group in &mut params.polytopes {
        for stage in group.iter_mut() {
            // keep the random normals, centre the region on the origin
            stage.b = DVector::from_element(stage.b.len(), 0.5);
        }
    }
    params
}

/// Share of the prediction error taken into the disturbance estimate each
/// step of [`closed_loop`].
const ESTIMATE_GAIN: f64 = 0.3;
/// Margin of [`closed_loop`]'s run-time regions around the vehicle and its
/// target, in the units of the bounded variable.
const REGION_MARGIN: f64 = 0.5;

/// A seeded closed loop of `steps` MPC steps, what a flight hands a solver.
///
/// The plant is the model with a disturbance (a constant bias drawn once,
/// up to 0.01, plus noise up to 0.002 on every plant state; for a regulation
/// problem kicks up to 0.25 on the second half of the states, the masses'
/// velocities), the controller the reference solver at the spec's settings,
/// warm-started, whose first input is applied. Each step carries the
/// measured state, the disturbance estimate (the prediction error, gain
/// 0.3), the eq. 10 target of a setpoint that jumps every quarter of the
/// loop (up to 1.5 on every output), a band of margin 0.5 holding the
/// vehicle and its target for every run-time bound, and for every polytope
/// group a rectangle turning slowly with the same property at every stage.
/// A regulation problem starts from a random plant state in [-1, 1].
pub fn closed_loop(problem: &Problem, seed: u64, steps: usize) -> Vec<Params> {
    let (nx, nu, ny) = (problem.nx(), problem.nu(), problem.ny());
    let mut rng = seeded(seed);
    let plant: Vec<bool> = (0..nx).map(|i| !is_input_state(problem, i)).collect();
    let unit = |rng: &mut ChaCha8Rng| rng.random_range(-1.0..=1.0);
    let bias = DVector::from_fn(
        nx,
        |i, _| if plant[i] { 0.01 * unit(&mut rng) } else { 0.0 },
    );
    let mut x = DVector::from_fn(nx, |i, _| {
        if plant[i] && !problem.tracking && i < nx / 2 {
            unit(&mut rng)
        } else {
            0.0
        }
    });
    let mut w_hat = DVector::zeros(nx);
    let mut setpoint = DVector::zeros(ny);
    let mut controller = fastmpc_codegen::reference::ReferenceSolver::new(problem);
    let leg = (steps / 4).max(1);
    let mut out = Vec::with_capacity(steps);
    for step in 0..steps {
        if step % leg == 0 {
            setpoint = DVector::from_fn(ny, |_, _| 1.5 * unit(&mut rng));
        }
        let mut params = Params::zeros(problem);
        params.x0.copy_from(&x);
        params.w.copy_from(&w_hat);
        if problem.tracking {
            params.target =
                fastmpc_codegen::instance::target::target_state(problem, &setpoint, &w_hat);
        }
        let value = |v: Var, p: &Params| match v {
            Var::State(i) => (p.x0[i], p.target[i]),
            Var::Input(_) => (0.0, 0.0),
        };
        for (slot, s) in problem.bound_slots.iter().enumerate() {
            let (now, goal) = value(s.var, &params);
            params.bounds[slot] = if s.upper {
                now.max(goal) + REGION_MARGIN
            } else {
                now.min(goal) - REGION_MARGIN
            };
        }
        for (g, group) in problem.polytopes.iter().enumerate() {
            let region = turning_rectangle(group, &params, step);
            params.polytopes[g] = vec![region; problem.horizon];
        }
        let _ = controller.solve(&params);
        let du = DVector::from_column_slice(&controller.z().as_slice()[..nu]);

        let noise = DVector::from_fn(nx, |i, _| match (plant[i], problem.tracking) {
            (false, _) => 0.0,
            (true, true) => bias[i] + 0.002 * unit(&mut rng),
            (true, false) if i >= nx / 2 => 0.25 * unit(&mut rng),
            (true, false) => 0.0,
        });
        let predicted = &problem.model.a * &x + &problem.model.b * &du + &w_hat;
        let next = &problem.model.a * &x + &problem.model.b * &du + noise;
        for i in (0..nx).filter(|&i| plant[i] && problem.tracking) {
            w_hat[i] += ESTIMATE_GAIN * (next[i] - predicted[i]);
        }
        x = next;
        out.push(params);
    }
    out
}

/// For a polytope group: a rectangle (in 2-D turned by an angle that drifts
/// with the step; else an axis-aligned box) holding the group's states now
/// and at the target, with [`REGION_MARGIN`] around both.
fn turning_rectangle(
    group: &fastmpc_codegen::spec::problem::PolytopeGroup,
    params: &Params,
    step: usize,
) -> PolytopeStage {
    let d = group.states.len();
    let now = DVector::from_fn(d, |j, _| params.x0[group.states[j]]);
    let goal = DVector::from_fn(d, |j, _| params.target[group.states[j]]);
    let normals = if d == 2 {
        let angle = 0.4 + 0.01 * step as f64;
        DMatrix::from_row_slice(2, 2, &[angle.cos(), angle.sin(), -angle.sin(), angle.cos()])
    } else {
        DMatrix::identity(d, d)
    };
    let faces = (2 * d).min(group.rows);
    let mut a = DMatrix::zeros(group.rows, d);
    let mut b = DVector::from_element(group.rows, 1e3);
    for face in 0..faces {
        let sign = if face % 2 == 0 { 1.0 } else { -1.0 };
        let n = normals.row(face / 2).transpose() * sign;
        let reach = n.dot(&now).max(n.dot(&goal));
        a.row_mut(face).copy_from(&n.transpose());
        b[face] = reach + REGION_MARGIN;
    }
    PolytopeStage { a, b }
}

/// A spec whose Phi pivot is zero at run time (Schur): `x2` has no weight and
/// only a soft polytope row whose coefficients arrive at run time; with
/// coefficient 0 on `x2` ([`zero_pivot_params`]) its pivot is exactly 0.
pub const ZERO_PIVOT_SPEC: &str = r#"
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

/// The instance of [`ZERO_PIVOT_SPEC`] that zeroes its pivot: x1(0) = 0.5 and
/// the row `x1 <= 1` at every stage (no coefficient on `x2`).
pub fn zero_pivot_params(problem: &Problem) -> Params {
    let mut params = Params::zeros(problem);
    params.x0[0] = 0.5;
    for stage in &mut params.polytopes[0] {
        stage.a[(0, 0)] = 1.0;
        stage.a[(0, 1)] = 0.0;
        stage.b[0] = 1.0;
    }
    params
}

/// The primal-dual point an interpreted solver description holds, in the
/// reference solver's order and widened to f64: `z = (du(0), x(1), ...,
/// du(T-1), x(T))`, the soft slacks stage by stage, then the multipliers of
/// the dynamics and of the terminal rows.
#[derive(Debug, Clone, PartialEq)]
pub struct MachinePoint {
    pub z: Vec<f64>,
    pub s: Vec<f64>,
    pub nu: Vec<f64>,
}

impl MachinePoint {
    /// The point of `machine`, which runs `program` (a description of `problem`).
    pub fn read<F: fastmpc_codegen::describe::interp::Float>(
        machine: &fastmpc_codegen::describe::interp::Machine<F>,
        program: &fastmpc_codegen::describe::Program,
        problem: &Problem,
    ) -> MachinePoint {
        let l = &program.layout;
        let wide = |v: &[F]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
        let (x, du) = (&machine.arrays[l.x.0], &machine.arrays[l.du.0]);
        let z = (0..problem.horizon)
            .flat_map(|k| wide(&du[k]).into_iter().chain(wide(&x[k + 1])))
            .collect();
        let s = match l.slack {
            Some(slack) => (0..=problem.horizon)
                .flat_map(|k| wide(&machine.arrays[slack.0][k][..l.soft_rows[k]]))
                .collect(),
            None => Vec::new(),
        };
        let mut nu: Vec<f64> = machine.arrays[l.nu.0][..problem.horizon]
            .iter()
            .flat_map(|stage| wide(stage))
            .collect();
        if let Some(terminal) = l.nu_terminal {
            nu.extend(wide(&machine.arrays[terminal.0][0]));
        }
        MachinePoint { z, s, nu }
    }

    /// `(z, s, nu)` in one vector.
    pub fn flat(&self) -> Vec<f64> {
        self.z
            .iter()
            .chain(&self.s)
            .chain(&self.nu)
            .copied()
            .collect()
    }
}

/// The reference solver's primal point `(z, s)`, the flat QP's variable
/// order (what Clarabel's `x` is compared with).
pub fn reference_point(solver: &ReferenceSolver) -> Vec<f64> {
    solver
        .z()
        .iter()
        .chain(solver.slacks().iter())
        .copied()
        .collect()
}

/// `max |x - y|` over the larger of 1 and the reference's magnitude.
pub fn scaled_distance(x: &[f64], reference: &[f64]) -> f64 {
    let range = reference.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    x.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / range
}

/// Largest `|x_i(T) - value|` over the terminal rows (`EF x(T) = eF`).
pub fn terminal_error(problem: &Problem, solver: &ReferenceSolver) -> f64 {
    let states = solver.states();
    let Some(xt) = states.last() else { return 0.0 };
    problem
        .terminal
        .iter()
        .map(|t| (xt[t.state] - t.value).abs())
        .fold(0.0, f64::max)
}
