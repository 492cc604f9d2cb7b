//! Single precision against double: the solver description run by the
//! interpreter in f32 (every operation rounded to f32, every constant and
//! parameter rounded once) and in f64, each warm-started by itself, on the
//! same closed loop (500 steps) of every shipped model.
//!
//! Measured per solve: the first input's error relative to the applied
//! input's range, the plan's (x(1..=T) relative to max(1, |x|)), the
//! residual norm of the f64 solver, of the f32 point (its true residual,
//! evaluated in f64 by the reference solver) and of the f64 point rounded to
//! f32 (the floor any f32 answer has), and whether the status code differs.
//! A third run, f64 arithmetic on the data rounded to f32, tells the part of
//! the error the rounded data alone make.
//!
//! `cargo test --release -p fastmpc-tests --test suite -- --include-ignored --nocapture f32_accuracy::`
//! prints the accuracy tables (docs/measurements.md), the study across kappa, the iteration count
//! and the horizon included (minutes).

use fastmpc_codegen::describe::interp::{Float, Machine, Observer, param_values};
use fastmpc_codegen::describe::ir::{ArrayId, Op, ScalarId};
use fastmpc_codegen::describe::{self, Program};
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::spec::problem::{Precision, Value, Var};
use fastmpc_codegen::{Params, Problem, StructuredQp};
use fastmpc_tests::{MODELS, MachinePoint, closed_loop, load_model, model_path};
use nalgebra::DVector;

/// One solve's outputs, in f64.
struct Solve {
    du0: Vec<f64>,
    /// x(1..=T), stage-major.
    plan: Vec<f64>,
    /// (z, s, nu) in the reference solver's order.
    z: Vec<f64>,
    s: Vec<f64>,
    nu: Vec<f64>,
    primal: f64,
    dual: f64,
    code: i32,
}

/// A solver description run in precision `F`, warm-started across solves.
struct Interpreted<'a, F: Float> {
    program: &'a Program,
    problem: &'a Problem,
    machine: Machine<F>,
}

impl<'a, F: Float> Interpreted<'a, F> {
    fn new(program: &'a Program, problem: &'a Problem) -> Self {
        Interpreted {
            program,
            problem,
            machine: Machine::zeroed(program).expect("a valid description"),
        }
    }

    fn solve(&mut self, params: &Params, iterations: usize) -> Solve {
        self.solve_observed(params, iterations, None)
    }

    fn solve_observed(
        &mut self,
        params: &Params,
        iterations: usize,
        observer: Option<&mut dyn Observer<F>>,
    ) -> Solve {
        let (p, m) = (self.program, &mut self.machine);
        let values = param_values(self.problem, params);
        m.run_observed(p, p.layout.solve, &values, iterations, observer);
        let l = &p.layout;
        let array = |id: ArrayId, stages: std::ops::Range<usize>| -> Vec<f64> {
            m.arrays[id.0][stages]
                .iter()
                .flatten()
                .map(|v| v.to_f64())
                .collect()
        };
        let MachinePoint { z, s, nu } = MachinePoint::read(m, p, self.problem);
        let t = self.problem.horizon;
        let scalar = |id: ScalarId| m.scalars[id.0].to_f64();
        let (primal, dual) = (scalar(l.status_primal), scalar(l.status_dual));
        Solve {
            du0: array(l.du, 0..1),
            plan: array(l.x, 1..t + 1),
            z,
            s,
            nu,
            primal,
            dual,
            code: scalar(l.status_code) as i32,
        }
    }
}

/// The range of applied input `j`: its hard box (on the remembered input in
/// the input-rate form), else 1.
fn input_range(problem: &Problem, j: usize) -> f64 {
    let var = if problem.input_rate {
        let per_axis = problem.nx() / problem.axes;
        let inputs = problem.nu() / problem.axes;
        let (axis, local) = (j / inputs, j % inputs);
        Var::State(axis * per_axis + per_axis - inputs + local)
    } else {
        Var::Input(j)
    };
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for row in problem.rows.iter().filter(|r| r.soft.is_none()) {
        if let ([(v, Value::Fixed(c))], Value::Fixed(rhs)) = (row.terms.as_slice(), row.rhs)
            && *v == var
        {
            if *c > 0.0 {
                hi = hi.min(rhs / c);
            } else {
                lo = lo.max(rhs / c);
            }
        }
    }
    if lo.is_finite() && hi.is_finite() {
        hi - lo
    } else {
        1.0
    }
}

/// Sorted samples with their quantiles.
struct Sample(Vec<f64>);

impl Sample {
    fn new(mut v: Vec<f64>) -> Sample {
        v.sort_by(f64::total_cmp);
        Sample(v)
    }
    fn quantile(&self, q: f64) -> f64 {
        self.0[((self.0.len() - 1) as f64 * q).round() as usize]
    }
    fn median(&self) -> f64 {
        self.quantile(0.5)
    }
    fn max(&self) -> f64 {
        *self.0.last().expect("samples")
    }
}

/// f64 arithmetic on data rounded to f32: every constant and parameter is
/// rounded once, as in f32, and nothing else. Against f64 it shows what the
/// rounded data alone change; with [`Promote`] it emulates f32 exactly.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
struct RoundedData(f64);

macro_rules! wide_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl std::ops::$trait for RoundedData {
            type Output = RoundedData;
            fn $method(self, other: RoundedData) -> RoundedData {
                RoundedData(self.0 $op other.0)
            }
        }
    };
}
wide_op!(Add, add, +);
wide_op!(Sub, sub, -);
wide_op!(Mul, mul, *);
wide_op!(Div, div, /);

impl std::ops::Neg for RoundedData {
    type Output = RoundedData;
    fn neg(self) -> RoundedData {
        RoundedData(-self.0)
    }
}

impl Float for RoundedData {
    const ZERO: RoundedData = RoundedData(0.0);
    fn from_f64(x: f64) -> RoundedData {
        RoundedData(f64::from(x as f32))
    }
    fn to_f64(self) -> f64 {
        self.0
    }
    fn sqrt(self) -> RoundedData {
        RoundedData(self.0.sqrt())
    }
    fn mul_add(self, b: RoundedData, c: RoundedData) -> RoundedData {
        RoundedData(self.0.mul_add(b.0, c.0))
    }
}

/// Mixed precision on [`RoundedData`]: every result is rounded to f32
/// except inside the blocks whose path contains `promoted` (an f64 result
/// rounded to f32 is the f32 result: 53 >= 2 * 24 + 2 bits, so the double
/// rounding is exact). With `promoted` empty this is f32; the blocks whose
/// promotion to f64 removes an f32 error are where its digits go.
struct Promote<'a> {
    promoted: &'a str,
}

impl Observer<RoundedData> for Promote<'_> {
    fn op(
        &mut self,
        blocks: &[&str],
        _: &Op,
        operands: &[RoundedData],
        r: RoundedData,
    ) -> RoundedData {
        let inside = !self.promoted.is_empty() && blocks.join(" / ").contains(self.promoted);
        if operands.is_empty() || inside {
            r
        } else {
            RoundedData(f64::from(r.0 as f32))
        }
    }
}

/// What one study of one setting measured.
struct Study {
    first_input: Sample,
    plan: Sample,
    /// The first input's error of f64 on data rounded to f32.
    data_only: Sample,
    /// Residual norms: the f64 solver's, the true one of the f32 point and
    /// of the f64 point rounded to f32 (both evaluated in f64).
    double: Sample,
    single: Sample,
    rounded: Sample,
    status_differs: usize,
    capped: (usize, usize),
    /// Solves whose first input differs by more than 1e-4 of its range, and
    /// how many of them the f64 solver did not converge on (residual > 1).
    far: (usize, usize),
    /// The largest first-input and plan errors over the solves the f64
    /// solver converged on (residual <= 1): where it has not, its answer is
    /// no answer to compare f32 with.
    converged_worst: (f64, f64),
    solves: usize,
}

/// The input error relative to its range, and the plan's relative to
/// max(1, |x|), of `got` against `reference`.
fn errors(got: &Solve, reference: &Solve, ranges: &[f64]) -> (f64, f64) {
    let first = got
        .du0
        .iter()
        .zip(&reference.du0)
        .zip(ranges)
        .map(|((a, b), r)| (a - b).abs() / r)
        .fold(0.0, f64::max);
    let scale = reference.plan.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let plan = got
        .plan
        .iter()
        .zip(&reference.plan)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    (first, plan)
}

/// Each precision runs the program described for it, as the generated
/// solvers do (the status's rounding floor is the precision's).
fn study(problem: &Problem, loop_params: &[Params], iterations: usize) -> Study {
    let described = |precision| {
        let options = describe::Options {
            precision: Some(precision),
            ..Default::default()
        };
        describe::describe(problem, options).expect("describes")
    };
    let (program32, program64) = (described(Precision::F32), described(Precision::F64));
    let mut single = Interpreted::<f32>::new(&program32, problem);
    let mut double = Interpreted::<f64>::new(&program64, problem);
    let mut data_only = Interpreted::<RoundedData>::new(&program64, problem);
    let reference = ReferenceSolver::new(problem);
    let ranges: Vec<f64> = (0..problem.nu()).map(|j| input_range(problem, j)).collect();
    let (mut first, mut plan, mut data) = (vec![], vec![], vec![]);
    let (mut r64, mut r32, mut rounded) = (vec![], vec![], vec![]);
    let (mut differs, mut capped, mut far) = (0, (0, 0), (0, 0));
    let mut converged_worst = (0.0f64, 0.0f64);
    for params in loop_params {
        let s = single.solve(params, iterations);
        let d = double.solve(params, iterations);
        let (e_first, e_plan) = errors(&s, &d, &ranges);
        first.push(e_first);
        plan.push(e_plan);
        data.push(errors(&data_only.solve(params, iterations), &d, &ranges).0);

        let norm = |p: f64, q: f64| (p * p + q * q).sqrt();
        let r_double = norm(d.primal, d.dual);
        r64.push(r_double);
        let qp = StructuredQp::new(problem, params);
        let true_norm = |z: &[f64], sl: &[f64], nu: &[f64], round: bool| {
            let v = |x: &[f64]| {
                DVector::from_iterator(
                    x.len(),
                    x.iter()
                        .map(|&y| if round { f64::from(y as f32) } else { y }),
                )
            };
            reference.residuals_at(&qp, &v(z), &v(sl), &v(nu)).norm()
        };
        r32.push(true_norm(&s.z, &s.s, &s.nu, false));
        rounded.push(true_norm(&d.z, &d.s, &d.nu, true));
        differs += usize::from(s.code != d.code);
        capped.0 += usize::from(s.code & 1 != 0);
        capped.1 += usize::from(d.code & 1 != 0);
        if e_first > 1e-4 {
            far.0 += 1;
            far.1 += usize::from(r_double > 1.0);
        }
        if r_double <= 1.0 {
            converged_worst = (
                converged_worst.0.max(e_first),
                converged_worst.1.max(e_plan),
            );
        }
    }
    Study {
        first_input: Sample::new(first),
        plan: Sample::new(plan),
        data_only: Sample::new(data),
        double: Sample::new(r64),
        single: Sample::new(r32),
        rounded: Sample::new(rounded),
        status_differs: differs,
        capped,
        far,
        converged_worst,
        solves: loop_params.len(),
    }
}

const INSTANCES: usize = 500;
/// Closed-loop steps per model when the long studies are off.
const SHORT_INSTANCES: usize = 100;

fn header() {
    println!(
        "| model | T | kappa | K | first input / range: median, max | f64 on f32 data: max | plan: median, max | residual f64: median, max | f32 point: median, max | f64 point in f32: median | status differs | capped f32, f64 | > 1e-4 (f64 unconverged) |"
    );
    println!("|---|---:|---:|---:|---|---:|---|---|---|---:|---:|---|---|");
}

/// Prints the study's row; returns it as JSON (for `fastmpc-measure f32-accuracy`).
fn row(problem: &Problem, iterations: usize, st: &Study) -> serde_json::Value {
    println!(
        "| `{}` | {} | {:.0e} | {iterations} | {:.1e}, {:.1e} | {:.1e} | {:.1e}, {:.1e} | {:.1e}, {:.1e} | {:.1e}, {:.1e} | {:.1e} | {} of {} | {}, {} | {} ({}) |",
        problem.name,
        problem.horizon,
        problem.settings.kappa,
        st.first_input.median(),
        st.first_input.max(),
        st.data_only.max(),
        st.plan.median(),
        st.plan.max(),
        st.double.median(),
        st.double.max(),
        st.single.median(),
        st.single.max(),
        st.rounded.median(),
        st.status_differs,
        st.solves,
        st.capped.0,
        st.capped.1,
        st.far.0,
        st.far.1,
    );
    serde_json::json!({
        "model": problem.name,
        "horizon": problem.horizon,
        "kappa": problem.settings.kappa,
        "iterations": iterations,
        "first_input_median": st.first_input.median(),
        "first_input_max": st.first_input.max(),
        "data_only_max": st.data_only.max(),
        "plan_median": st.plan.median(),
        "plan_max": st.plan.max(),
        "residual_f64_median": st.double.median(),
        "residual_f64_max": st.double.max(),
        "residual_f32_median": st.single.median(),
        "residual_f32_max": st.single.max(),
        "residual_rounded_f64_median": st.rounded.median(),
        "status_differs": st.status_differs,
        "solves": st.solves,
        "capped_f32": st.capped.0,
        "capped_f64": st.capped.1,
        "far": st.far.0,
        "far_f64_unconverged": st.far.1,
    })
}

/// The closed loop of a shipped model (the same for every setting studied).
fn shipped_loop(problem: &Problem) -> Vec<Params> {
    closed_loop(problem, 0xf32 ^ problem.name.len() as u64, instances())
}

/// The closed loop's length: `INSTANCES` with FASTMPC_FULL_TESTS=1, else
/// `SHORT_INSTANCES` (said once).
fn instances() -> usize {
    static FULL: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let full = *FULL.get_or_init(|| {
        fastmpc_tests::full_tests(
            "f32_accuracy",
            &format!("closed loops of {SHORT_INSTANCES} of {INSTANCES} steps"),
        )
    });
    if full { INSTANCES } else { SHORT_INSTANCES }
}

/// At the shipped settings f32 answers what f64 answers to a few f32
/// roundings: wherever the f64 solver has converged (residual <= 1), the
/// first input within 1e-4 of its range and the plan within 1e-3; the same
/// status on all but 1 % of the solves; and a residual within 10 times the
/// floor of the f64 solution rounded to f32. (The short loop's setpoint
/// jumps every 25 steps instead of 125: `crazyflie_t20` then meets a few
/// solves that f64 does not converge on at its K = 5, where the two
/// precisions' unconverged iterates part by up to 1e-3 of the range.)
#[test]
fn f32_against_f64_on_the_closed_loop() {
    header();
    let mut rows = Vec::new();
    for name in MODELS {
        let problem = load_model(name);
        let iterations = problem.settings.iterations;
        let st = study(&problem, &shipped_loop(&problem), iterations);
        rows.push(row(&problem, iterations, &st));
        let (first, plan) = st.converged_worst;
        assert!(
            first <= 1e-4,
            "{name}: first input {first:.1e} where f64 converged"
        );
        assert!(plan <= 1e-3, "{name}: plan {plan:.1e} where f64 converged");
        assert!(st.status_differs * 100 <= st.solves, "{name}: statuses");
        assert!(
            st.single.median() <= 10.0 * st.rounded.median(),
            "{name}: the f32 residual {:.1e} against the floor {:.1e}",
            st.single.median(),
            st.rounded.median()
        );
    }
    // For `fastmpc-measure f32-accuracy`: the table of docs/measurements.md.
    let dir = fastmpc_tests::c::target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&dir).expect("create target/measurements");
    let file = dir.join("f32-accuracy.json");
    let json = serde_json::json!({ "steps": instances(), "rows": rows });
    std::fs::write(&file, serde_json::to_string_pretty(&json).expect("JSON"))
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

/// `spec` of a shipped model with another horizon.
fn with_horizon(name: &str, horizon: usize) -> Problem {
    let path = model_path(name);
    let text = std::fs::read_to_string(&path).expect("read the spec");
    let (before, after) = text.split_once("\nhorizon = ").expect("a horizon line");
    let rest = after.split_once('\n').map_or("", |(_, r)| r);
    let text = format!("{before}\nhorizon = {horizon}\n{rest}");
    fastmpc_codegen::spec::parse(&text, &format!("{name}.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// How the f32 error changes with the iteration count (at the spec's
/// kappa), with kappa (at the spec's iterations) and with the horizon (the
/// axis model); and, at kappa = 1e-4 on the axis, which part of the solve
/// the error comes from (the f32 run with one part promoted to f64).
#[test]
#[ignore = "minutes: the study across kappa, the iteration count and the horizon"]
fn f32_against_f64_across_kappa_iterations_and_horizon() {
    header();
    for name in MODELS {
        let problem = load_model(name);
        let loop_params = shipped_loop(&problem);
        let iterations = problem.settings.iterations;
        for k in [3, iterations, 12, 25] {
            let _ = row(&problem, k, &study(&problem, &loop_params, k));
        }
        for kappa in [1e-1, 1e-3, 1e-4] {
            let mut p = problem.clone();
            p.settings.kappa = kappa;
            let _ = row(&p, iterations, &study(&p, &loop_params, iterations));
        }
    }
    for horizon in [10, 30, 60] {
        let problem = with_horizon("ardrone_axis", horizon);
        let iterations = problem.settings.iterations;
        let loop_params = shipped_loop(&problem);
        let _ = row(
            &problem,
            iterations,
            &study(&problem, &loop_params, iterations),
        );
    }

    let mut problem = load_model("ardrone_axis");
    let loop_params = shipped_loop(&problem);
    problem.settings.kappa = 1e-4;
    let program = describe::describe(&problem, Default::default()).expect("describes");
    let iterations = problem.settings.iterations;
    let mut double = Interpreted::<f64>::new(&program, &problem);
    let reference: Vec<Solve> = loop_params
        .iter()
        .map(|p| double.solve(p, iterations))
        .collect();
    let ranges = [input_range(&problem, 0)];
    println!("\nardrone_axis at kappa = 1e-4, f32 with one part of the solve in f64:");
    for promoted in [
        "",
        "solve / start",
        "solve / iterate",
        "solve / finish",
        "solve",
    ] {
        let mut mixed = Interpreted::<RoundedData>::new(&program, &problem);
        let worst = loop_params
            .iter()
            .zip(&reference)
            .map(|(p, d)| {
                let got = mixed.solve_observed(p, iterations, Some(&mut Promote { promoted }));
                errors(&got, d, &ranges).0
            })
            .fold(0.0, f64::max);
        println!("  in f64: {promoted:?}: first input error up to {worst:.1e} of its range");
    }
}

/// The f64 machine with every value it keeps between solves (the warm
/// start) rounded to f32 after each solve: f64 arithmetic whose only f32 is
/// what the f32 solver stores.
fn round_kept_state(machine: &mut Machine<f64>) {
    for v in machine.arrays.iter_mut().flatten().flatten() {
        *v = f64::from(*v as f32);
    }
    for v in &mut machine.scalars {
        *v = f64::from(*v as f32);
    }
}

/// Where f32 and f64 part at small kappa, and why: beside f32 against f64
/// at K iterations, (a) f64 whose warm start is rounded to f32 after each
/// solve (a perturbation of 6e-8 of each kept value, no f32 arithmetic at
/// all) against f64, and (b) each of f32 and f64 at K against the optimum
/// (f64 at 60 iterations, residual below 1e-6 on every solve checked).
/// Measured (docs/measurements.md, "f32 at small kappa"): where f32 parts from f64 by more
/// than its rounding, f64 itself has not converged, and f32 at K is as far
/// from the optimum as f64 at K; the rounded warm start alone moves f64
/// much less, so the parting comes from the rounding of the unconverged
/// iterations themselves (the line search's steps), not from one operation
/// that loses digits. Once K converges, f32 agrees with f64 and the optimum
/// to its rounding again.
#[test]
#[ignore = "minutes: f32 against f64 and the optimum at small kappa"]
fn f32_at_small_kappa_is_as_close_to_the_optimum_as_f64() {
    const OPTIMUM_ITERATIONS: usize = 60;
    println!(
        "| model | kappa | K | f32 vs f64: max | f64 with f32 warm start vs f64: max | f64 vs optimum: max | f32 vs optimum: max | f64 residual > 1 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    for name in ["ardrone_axis", "ardrone_planar"] {
        let base = load_model(name);
        let loop_params = shipped_loop(&base);
        let ranges: Vec<f64> = (0..base.nu()).map(|j| input_range(&base, j)).collect();
        for kappa in [1e-2, 1e-4, 1e-5] {
            let mut problem = base.clone();
            problem.settings.kappa = kappa;
            let program = describe::describe(&problem, Default::default()).expect("describes");
            let mut converged = Interpreted::<f64>::new(&program, &problem);
            let optimum: Vec<Solve> = loop_params
                .iter()
                .map(|p| converged.solve(p, OPTIMUM_ITERATIONS))
                .collect();
            let worst_residual = optimum
                .iter()
                .map(|s| s.primal.hypot(s.dual))
                .fold(0.0, f64::max);
            assert!(
                worst_residual < 1e-6,
                "{name} at kappa {kappa:e}: the optimum's residual {worst_residual:e}"
            );
            for k in [6, 12, 25] {
                let mut single = Interpreted::<f32>::new(&program, &problem);
                let mut double = Interpreted::<f64>::new(&program, &problem);
                let mut perturbed = Interpreted::<f64>::new(&program, &problem);
                let mut worst = [0.0f64; 4];
                let mut unconverged = 0;
                for (p, best) in loop_params.iter().zip(&optimum) {
                    let (s, d) = (single.solve(p, k), double.solve(p, k));
                    let e = perturbed.solve(p, k);
                    round_kept_state(&mut perturbed.machine);
                    let errs = [
                        errors(&s, &d, &ranges).0,
                        errors(&e, &d, &ranges).0,
                        errors(&d, best, &ranges).0,
                        errors(&s, best, &ranges).0,
                    ];
                    for (w, e) in worst.iter_mut().zip(errs) {
                        *w = w.max(e);
                    }
                    unconverged += usize::from(d.primal.hypot(d.dual) > 1.0);
                }
                println!(
                    "| `{name}` | {kappa:.0e} | {k} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {unconverged} of {} |",
                    worst[0],
                    worst[1],
                    worst[2],
                    worst[3],
                    loop_params.len()
                );
                rows.push(serde_json::json!({
                    "model": name,
                    "kappa": kappa,
                    "iterations": k,
                    "f32_vs_f64_max": worst[0],
                    "f64_rounded_warm_start_vs_f64_max": worst[1],
                    "f64_vs_optimum_max": worst[2],
                    "f32_vs_optimum_max": worst[3],
                    "f64_unconverged": unconverged,
                    "solves": loop_params.len(),
                    "optimum_residual_max": worst_residual,
                }));
                // f32 is never much farther from the optimum than f64 is
                // (what its rounding of the first input allows beside it).
                assert!(
                    worst[3] <= 2.0 * worst[2] + 1e-4,
                    "{name} at kappa {kappa:e}, K = {k}: f32 {:.1e} from the optimum, f64 {:.1e}",
                    worst[3],
                    worst[2]
                );
            }
        }
    }
    // For `fastmpc-measure f32-small-kappa`: the table of docs/measurements.md.
    let dir = fastmpc_tests::c::target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&dir).expect("create target/measurements");
    let file = dir.join("f32-small-kappa.json");
    let json = serde_json::json!({
        "steps": instances(),
        "optimum_iterations": OPTIMUM_ITERATIONS,
        "rows": rows,
    });
    std::fs::write(&file, serde_json::to_string_pretty(&json).expect("JSON"))
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}
