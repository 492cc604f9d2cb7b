//! The status codes of a solve, driven case by case in the generated Rust, the
//! emitted C (through `tests/c/harness.c`) and the reference solver, as a
//! library user would meet them (issue 12, item 3):
//!
//! - bad run-time parameters (a NaN or infinite `x0`, crossed run-time
//!   bounds) are `InvalidParams` before any arithmetic, and the warm start
//!   they meet is kept: the next sane solve is the one it would have been;
//! - a solve that ends non-finite (`x0 = 1e300`) is `NotFinite`, and one in
//!   which no iteration moved (0 iterations; a zero pivot) is `Stalled`;
//!   neither poisons the next solve: it starts cold by itself, so it equals a
//!   solve after `reset`, bit for bit;
//! - `is_good` is false for each of them and true for the sane solves.
//!
//! The Rust and the C answer every step alike, bit for bit; the reference
//! (an independent implementation of the same rules) gives the same codes.

use fastmpc_codegen::describe::{Options, interp};
use fastmpc_codegen::instance::params_file::{bound_name, default_params};
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::spec::problem::StatusCode;
use fastmpc_codegen::{Params, Problem, pipeline};
use fastmpc_tests::c::*;
use fastmpc_tests::{ZERO_PIVOT_SPEC, load_model, zero_pivot_params};

const TMP: &str = env!("CARGO_TARGET_TMPDIR");

fn solve(params: &Params, iterations: u32) -> Step {
    Step::Solve {
        params: params.clone(),
        iterations,
        step_by_step: false,
    }
}

fn outcomes(answers: &[Answer]) -> Vec<&Outcome> {
    answers
        .iter()
        .map(|a| match a {
            Answer::Solve(o) => o,
            Answer::Target(_) => panic!("only solves here"),
        })
        .collect()
}

/// The C harness's answers for `problem` (its C emitted from `text` when
/// given, else the shipped model).
fn c_answers(problem: &Problem, spec: Option<&str>, tag: &str, steps: &[Step]) -> Vec<Answer> {
    if !require("gcc", "the C half of the status-code test") {
        return Vec::new();
    }
    let dir = scratch(TMP, tag);
    let folder = match spec {
        None => emit_model(&problem.name, &dir),
        Some(text) => {
            let folder = dir.join(&problem.name);
            let config = fastmpc_codegen::emit::c::Config::new(format!("{}.toml", problem.name));
            pipeline::parse(text, "status.toml", Options::default())
                .and_then(|m| m.write_c_folder(&config, &folder))
                .expect("the spec emits");
            folder
        }
    };
    let binary = dir.join("harness");
    compile_harness("gcc", &folder, &problem.name, &["-O2"], &binary).unwrap();
    let out = run(&binary, None, &stdin_text(problem, steps)).unwrap();
    parse_answers(&out)
}

/// The reference's codes for the same steps (a fresh solver, warm between
/// solves, `Reset` forgetting the warm start).
fn reference_codes(problem: &Problem, steps: &[Step]) -> Vec<StatusCode> {
    let mut solver = ReferenceSolver::new(problem);
    let mut codes = Vec::new();
    for step in steps {
        match step {
            Step::Reset => solver.reset(),
            Step::Solve {
                params, iterations, ..
            } => {
                let status =
                    solver.solve_with(params, *iterations as usize, problem.settings.kappa);
                codes.push(status.code);
            }
            Step::Target { .. } => unreachable!(),
        }
    }
    codes
}

fn with_x0(params: &Params, value: f64) -> Params {
    let mut p = params.clone();
    p.x0[0] = value;
    p
}

#[test]
fn bad_parameters_and_failed_solves_have_their_codes_and_never_poison_the_next_solve() {
    let problem = load_model("ardrone_axis");
    let sane = default_params(&problem);
    let k = problem.settings.iterations as u32;
    let mut crossed = sane.clone();
    let slot =
        |name: &str| (0..problem.bound_slots.len()).find(|&i| bound_name(&problem, i) == name);
    let (lower, upper) = (slot("lower_p"), slot("upper_p"));
    let (lower, upper) = (lower.expect("lower_p"), upper.expect("upper_p"));
    crossed.bounds[lower] = 1.0;
    crossed.bounds[upper] = -1.0;
    let steps = vec![
        solve(&sane, k),                          // 0: warm-up, good
        solve(&with_x0(&sane, f64::NAN), k),      // 1: InvalidParams
        solve(&sane, k),                          // 2: = the second of two sane solves
        solve(&with_x0(&sane, f64::INFINITY), k), // 3: InvalidParams
        solve(&crossed, k),                       // 4: InvalidParams
        solve(&with_x0(&sane, 1e300), k),         // 5: NotFinite
        solve(&sane, k),                          // 6: = a cold solve
        solve(&sane, 0),                          // 7: Stalled (nothing moved)
        solve(&sane, k),                          // 8: = a cold solve
        Step::Reset,
        solve(&sane, k), // 9: the cold solve
        solve(&sane, k), // 10: the second of two sane solves
    ];
    let expected = [
        StatusCode::Ok,
        StatusCode::InvalidParams,
        StatusCode::Ok,
        StatusCode::InvalidParams,
        StatusCode::InvalidParams,
        StatusCode::NotFinite,
        StatusCode::Ok,
        StatusCode::Stalled,
        StatusCode::Ok,
        StatusCode::Ok,
        StatusCode::Ok,
    ];
    let rust = rust_answers(&problem, &steps);
    let got = outcomes(&rust);
    let codes: Vec<i32> = got.iter().map(|o| o.code).collect();
    let good = |c: StatusCode| c.is_usable();
    // Sane solves of the default instance may end PrimalResidual (a
    // fixed-iteration solve not converged): both are usable.
    for (i, (&code, want)) in codes.iter().zip(expected).enumerate() {
        if good(want) {
            assert!(
                code == StatusCode::Ok as i32 || code == StatusCode::PrimalResidual as i32,
                "solve {i}: code {code}, expected a usable code"
            );
        } else {
            assert_eq!(code, want as i32, "solve {i}");
        }
    }
    let codes_of = |c: &[StatusCode]| c.iter().map(|&c| c as i32).collect::<Vec<_>>();
    assert_eq!(
        codes,
        codes_of(&reference_codes(&problem, &steps)),
        "the reference gives the same codes"
    );
    // Invalid parameters changed nothing; failed solves left a cold start.
    assert_eq!(got[2], got[10], "after InvalidParams: the warm solve");
    assert_eq!(got[6], got[9], "after NotFinite: the cold solve");
    assert_eq!(got[8], got[9], "after Stalled: the cold solve");
    assert_ne!(
        got[9], got[10],
        "warm and cold solves differ (the check can fail)"
    );
    // InvalidParams computed nothing: every returned value is the start's.
    assert_eq!(got[1].iterations, 0);

    let c = c_answers(&problem, None, "status-axis", &steps);
    if !c.is_empty() {
        assert_same_bits("status codes, axis", &c, &rust);
    }
}

/// A zero pivot (Schur: a state with no weight whose only row is a soft
/// polytope row with a zero coefficient on it) gives no direction in any
/// iteration: the solve is `Stalled`, in the C, the interpreter (which the
/// Rust equals bit for bit) and the reference, and it is not good.
#[test]
fn a_solve_that_never_moves_is_stalled_in_c_and_the_reference() {
    let accepted =
        pipeline::parse(ZERO_PIVOT_SPEC, "pivot.toml", Options::default()).expect("valid");
    let problem = accepted.problem.clone();
    let params = zero_pivot_params(&problem);
    let k = problem.settings.iterations as u32;
    let steps = vec![solve(&params, k)];
    assert_eq!(reference_codes(&problem, &steps), [StatusCode::Stalled]);
    assert!(!StatusCode::Stalled.is_usable());

    let program = &accepted.program;
    let pv = interp::param_values(&problem, &params);
    let mut machine = interp::Machine::new(program).expect("a valid description");
    machine.run(program, program.layout.solve, &pv, k as usize);
    let code = machine.scalars[program.layout.status_code.0];
    assert_eq!(code, StatusCode::Stalled as i32 as f64, "interpreter");

    let c = c_answers(&problem, Some(ZERO_PIVOT_SPEC), "status-pivot", &steps);
    if !c.is_empty() {
        let c = outcomes(&c);
        assert_eq!(c[0].code, StatusCode::Stalled as i32, "C");
        assert_eq!(c[0].iterations, k);
    }
}

/// The axis model with a line search that gives up after one shrink of
/// 0.999 (`max_backtracks = 1`, `beta = 0.999`): from the cold start at
/// rest, one iteration takes the step the decrease test refused, and the
/// residual measured at the returned point is above the start's:
/// `ResidualGrew`, in the reference, the interpreter and the C alike, not
/// good, and the warm start is kept (the next solve is warm: not the cold
/// solve).
#[test]
fn a_step_the_decrease_test_refused_makes_the_residual_grow() {
    let text = std::fs::read_to_string(fastmpc_tests::model_path("ardrone_axis"))
        .expect("the axis model")
        .replace("max_backtracks = 30", "max_backtracks = 1")
        .replace("beta = 0.9\n", "beta = 0.999\n");
    assert!(text.contains("max_backtracks = 1") && text.contains("beta = 0.999"));
    let accepted = pipeline::parse(&text, "grew.toml", Options::default()).expect("valid");
    let problem = accepted.problem.clone();
    let mut params = default_params(&problem);
    params.x0.fill(0.0);
    params.target[0] = 1.0;
    let steps = vec![
        solve(&params, 1),
        solve(&params, 1),
        Step::Reset,
        solve(&params, 1),
    ];
    let reference = reference_codes(&problem, &steps);
    assert_eq!(reference[0], StatusCode::ResidualGrew, "{reference:?}");
    assert!(!StatusCode::ResidualGrew.is_usable());
    assert!(!StatusCode::ResidualGrew.forgets_warm_start());

    let program = &accepted.program;
    let pv = interp::param_values(&problem, &params);
    let mut machine = interp::Machine::new(program).expect("a valid description");
    machine.run(program, program.layout.solve, &pv, 1);
    let code = machine.scalars[program.layout.status_code.0];
    assert_eq!(code, StatusCode::ResidualGrew as i32 as f64, "interpreter");
    let start = machine.scalars[program.layout.status_start.0];
    let (p, d) = (
        machine.scalars[program.layout.status_primal.0],
        machine.scalars[program.layout.status_dual.0],
    );
    assert!(
        p.hypot(d) > start,
        "the residual grew: {} > {start}",
        p.hypot(d)
    );

    let c = c_answers(&problem, Some(&text), "status-grew", &steps);
    if !c.is_empty() {
        let c = outcomes(&c);
        let codes: Vec<i32> = c.iter().map(|o| o.code).collect();
        let want: Vec<i32> = reference.iter().map(|&c| c as i32).collect();
        assert_eq!(codes, want, "C against the reference");
        assert_ne!(
            c[1], c[2],
            "the solve after ResidualGrew is warm (not the cold one)"
        );
    }
}
