//! Hard rows the start breaks (issue 17): the planar model with its polytope
//! rows made hard (and, in a second family, its speed box made hard too),
//! on a seeded family of run-time regions: starts inside moving out, starts
//! outside, regions the plan can keep to and regions it cannot. Clarabel, on
//! the flat QP `export-qp` writes, says which are feasible and what the
//! optimum is.
//!
//! - No solve says `Ok` at a point that breaks a row of the QP (hard rows,
//!   dynamics, terminal rows, soft rows with their slacks) by more than the
//!   primal tolerance, measured independently on the flat QP: in the
//!   reference (the spec's 6 iterations and a long solve) and in the
//!   interpreted description (f64 and f32), which runs the generated code's
//!   arithmetic;
//! - the continuation (`solve --converge`) reaches Clarabel's optimum on
//!   every feasible case and says `Ok`; on an infeasible one no solve says
//!   `Ok`;
//! - the issue's repro: the long solve (100 iterations, kappa 1e-6) reaches
//!   Clarabel's optimum 824.10 with status `Ok`;
//! - the interpreted description equals the reference bit for bit (status
//!   code, residuals, the whole point) on every case, and the emitted C
//!   (through `tests/c/harness.c`) equals the interpreted description bit
//!   for bit on the family's solves, warm-started one after the other and
//!   cold, in f64 and f32.

use fastmpc_codegen::describe::{self, Program, interp};
use fastmpc_codegen::instance::export::export_qp;
use fastmpc_codegen::instance::params_file::parse_params;
use fastmpc_codegen::reference::{ReferenceSolver, Status, converge};
use fastmpc_codegen::spec::problem::StatusCode;
use fastmpc_codegen::{Params, Problem};
use fastmpc_tests::c::{
    Answer, Step, assert_same_bits, compile_harness, harness_real, interpreted_answers_of,
    parse_answers, require, run, scratch, stdin_text,
};
use fastmpc_tests::{MachinePoint, clarabel_solve, model_path, reference_point, seeded};

const TMP: &str = env!("CARGO_TARGET_TMPDIR");
use rand::Rng;

/// The long solve of the issue.
const LONG_ITERATIONS: usize = 100;
const LONG_KAPPA: f64 = 1e-6;
/// The final kappa of the continuation the family is compared with Clarabel at.
const CONVERGE_KAPPA: f64 = 1e-8;

/// The shipped planar model with `soft = ...` removed from the polytopes
/// (and from the speed box when `hard_speed`).
fn planar_hard(hard_speed: bool) -> String {
    let text = std::fs::read_to_string(model_path("ardrone_planar")).expect("the planar model");
    let soft = "\nsoft = { rho1 = 100.0, rho2 = 1000.0 }";
    let polytope = format!("rows = 4{soft}");
    let speed = format!("upper = 0.5{soft}");
    assert!(
        text.contains(&polytope) && text.contains(&speed),
        "the shipped planar model changed"
    );
    let mut out = text.replace(&polytope, "rows = 4");
    if hard_speed {
        out = out.replace(&speed, "upper = 0.5");
    }
    let name = if hard_speed {
        "planar_hard_speed"
    } else {
        "planar_hard"
    };
    out.replace("name = \"ardrone_planar\"", &format!("name = \"{name}\""))
}

fn parse(text: &str) -> Problem {
    fastmpc_codegen::spec::parse(text, "planar_hard.toml").expect("the hard planar spec parses")
}

/// A params file: x0, the setpoint and one region held over the horizon.
fn params_json(x0: [f64; 8], setpoint: [f64; 2], a: &[[f64; 2]], b: &[f64]) -> String {
    format!(
        r#"{{"x0": {x0:?}, "setpoint": {setpoint:?}, "polytopes": [{{"a": {a:?}, "b": {b:?}}}]}}"#
    )
}

/// One case of the family: a rotated rectangle around (1, 1), x0 inside
/// (moving out) or outside it, a setpoint inside or outside.
struct Case {
    what: String,
    params: Params,
}

fn family(problem: &Problem, seed: u64, n: usize) -> Vec<Case> {
    let mut rng = seeded(seed);
    (0..n)
        .map(|i| {
            let theta: f64 = rng.random_range(0.0..std::f64::consts::FRAC_PI_2);
            let (hx, hy) = (rng.random_range(0.2..0.8), rng.random_range(0.2..0.8));
            let c = [
                1.0 + rng.random_range(-0.2..0.2),
                1.0 + rng.random_range(-0.2..0.2),
            ];
            let (cs, sn) = (theta.cos(), theta.sin());
            let normals = [[cs, sn], [-cs, -sn], [-sn, cs], [sn, -cs]];
            let half = [hx, hx, hy, hy];
            let b: Vec<f64> = normals
                .iter()
                .zip(half)
                .map(|(a, h)| a[0] * c[0] + a[1] * c[1] + h)
                .collect();
            let outside = i % 4 == 3;
            let reach = if outside {
                1.3
            } else {
                rng.random_range(0.0..0.9)
            };
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let p = [
                c[0] + reach * (angle.cos() * cs * hx - angle.sin() * sn * hy),
                c[1] + reach * (angle.cos() * sn * hx + angle.sin() * cs * hy),
            ];
            let speed = rng.random_range(0.0..1.5);
            let (vx, vy) = (speed * angle.cos(), speed * angle.sin());
            let x0 = [p[0], vx, 0.0, 0.0, p[1], vy, 0.0, 0.0];
            let setpoint = if rng.random_bool(0.5) {
                c
            } else {
                [
                    c[0] + rng.random_range(-2.0..2.0),
                    c[1] + rng.random_range(-2.0..2.0),
                ]
            };
            let text = params_json(x0, setpoint, &normals, &b);
            Case {
                what: format!(
                    "case {i} ({}): {text}",
                    if outside { "outside" } else { "inside" }
                ),
                params: parse_params(problem, &text, "case.json").expect("the case's params"),
            }
        })
        .collect()
}

/// The largest violation of the flat QP's rows at the reference's point.
fn violation(problem: &Problem, params: &Params, solver: &ReferenceSolver) -> f64 {
    export_qp(problem, params).max_violation(&reference_point(solver))
}

/// `Ok` only where the point holds every row of the QP within the tolerance.
fn assert_ok_is_true(
    what: &str,
    problem: &Problem,
    params: &Params,
    solver: &ReferenceSolver,
    s: &Status,
) {
    if s.code == StatusCode::Ok {
        let v = violation(problem, params, solver);
        assert!(
            v <= problem.settings.primal_tolerance * 1.000_001,
            "{what}: status Ok with a row of the QP broken by {v:.3e}: {s:?}"
        );
    }
}

/// The interpreted description's solve of `params` (cold), in precision F.
fn interpreted<F: interp::Float>(
    program: &Program,
    problem: &Problem,
    params: &Params,
    iterations: usize,
) -> (interp::Machine<F>, StatusCode) {
    let mut machine = interp::Machine::<F>::zeroed(program).expect("a valid description");
    machine.run(
        program,
        program.layout.solve,
        &interp::param_values(problem, params),
        iterations,
    );
    let code = StatusCode::from_value(machine.scalars[program.layout.status_code.0].to_f64());
    (machine, code)
}

/// Every row of the flat QP at an interpreted point, within the tolerance
/// when the status is `Ok`.
fn assert_machine_ok_is_true<F: interp::Float>(
    what: &str,
    program: &Program,
    problem: &Problem,
    params: &Params,
    machine: &interp::Machine<F>,
    code: StatusCode,
    tolerance: f64,
) {
    if code == StatusCode::Ok {
        let point = MachinePoint::read(machine, program, problem);
        let x: Vec<f64> = point.z.iter().chain(&point.s).copied().collect();
        let v = export_qp(problem, params).max_violation(&x);
        assert!(
            v <= tolerance,
            "{what}: interpreted Ok with a row broken by {v:.3e}"
        );
    }
}

struct Counts {
    cases: usize,
    feasible: usize,
    long_ok: usize,
    long_at_optimum: usize,
    short_ok: usize,
    converged_at_optimum: usize,
}

fn run_family(hard_speed: bool, seed: u64, n: usize) -> Counts {
    let text = planar_hard(hard_speed);
    let problem = parse(&text);
    let program = describe::describe(&problem, Default::default()).expect("describes");
    let mut program_f32 = program.clone();
    program_f32.precision = fastmpc_codegen::spec::problem::Precision::F32;
    let mut counts = Counts {
        cases: n,
        feasible: 0,
        long_ok: 0,
        long_at_optimum: 0,
        short_ok: 0,
        converged_at_optimum: 0,
    };
    for case in family(&problem, seed, n) {
        let (what, params) = (&case.what, &case.params);
        let clarabel = clarabel_solve(&export_qp(&problem, params));
        let feasible = clarabel.solved();
        counts.feasible += usize::from(feasible);

        // the spec's solve, reference and interpreted, bit for bit
        let mut short = ReferenceSolver::new(&problem);
        let s = short.solve(params);
        assert_ok_is_true(
            &format!("{what}, 6 iterations"),
            &problem,
            params,
            &short,
            &s,
        );
        counts.short_ok += usize::from(s.code == StatusCode::Ok);
        let (machine, code) = interpreted::<f64>(&program, &problem, params, program.iterations);
        assert_eq!(code, s.code, "{what}: interpreted code");
        let point = MachinePoint::read(&machine, &program, &problem);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&point.z),
            bits(short.z().as_slice()),
            "{what}: z bit for bit"
        );
        let l = &program.layout;
        assert_eq!(
            machine.scalars[l.status_primal.0].to_bits(),
            s.primal_residual.to_bits(),
            "{what}: primal residual bit for bit"
        );
        assert_eq!(
            machine.scalars[l.status_dual.0].to_bits(),
            s.dual_residual.to_bits(),
            "{what}: dual residual bit for bit"
        );
        let (m32, code32) = interpreted::<f32>(&program_f32, &problem, params, program.iterations);
        // f32 rounds the rows' slacks at about 1e-7 of the positions
        assert_machine_ok_is_true(
            &format!("{what}, f32"),
            &program_f32,
            &problem,
            params,
            &m32,
            code32,
            1e-4,
        );

        // the long solve of the issue
        let mut long = ReferenceSolver::new(&problem);
        let l_status = long.solve_with(params, LONG_ITERATIONS, LONG_KAPPA);
        assert_ok_is_true(&format!("{what}, long"), &problem, params, &long, &l_status);
        let (ml, codel) = interpreted::<f64>(&program, &problem, params, LONG_ITERATIONS);
        assert_eq!(
            codel,
            {
                // the interpreted solve runs the spec's kappa: compare with the same
                let mut r = ReferenceSolver::new(&problem);
                r.solve_with(params, LONG_ITERATIONS, problem.settings.kappa)
                    .code
            },
            "{what}: interpreted long code"
        );
        assert_machine_ok_is_true(
            &format!("{what}, long interpreted"),
            &program,
            &problem,
            params,
            &ml,
            codel,
            1.000_001e-6,
        );

        if !feasible {
            for (name, code) in [("6 iterations", s.code), ("long", l_status.code)] {
                assert_ne!(
                    code,
                    StatusCode::Ok,
                    "{what}: {name} says Ok on an infeasible QP ({:?})",
                    clarabel.status
                );
            }
            continue;
        }
        let objective = |solver: &ReferenceSolver| {
            export_qp(&problem, params).objective_at(solver.z(), solver.slacks())
        };
        let optimum = clarabel.objective;
        let close =
            |j: f64, slack: f64| (j - optimum).abs() <= 1e-6 * optimum.abs().max(1.0) + slack;
        if l_status.code == StatusCode::Ok {
            counts.long_ok += 1;
            counts.long_at_optimum +=
                usize::from(close(objective(&long), 1e-3 * optimum.abs().max(1.0)));
        }
        let done = converge(&problem, params, CONVERGE_KAPPA);
        assert_eq!(
            done.status.code,
            StatusCode::Ok,
            "{what}: the continuation's status"
        );
        let j = objective(&done.solver);
        let gap = done.status.gap_bound;
        assert!(
            close(j, gap),
            "{what}: the continuation's objective {j} against Clarabel's {optimum} (gap bound {gap:.1e})"
        );
        counts.converged_at_optimum += 1;
    }
    eprintln!(
        "hard rows (hard speed: {hard_speed}, seed {seed}): {} cases, {} feasible; 6 iterations Ok {}; long solve Ok {} (at Clarabel's optimum within 1e-3: {}); continuation at the optimum {}",
        counts.cases,
        counts.feasible,
        counts.short_ok,
        counts.long_ok,
        counts.long_at_optimum,
        counts.converged_at_optimum
    );
    write_counts(hard_speed, seed, &counts);
    counts
}

/// The family's counts as `target/measurements/hard-rows-<seed>.json`, from
/// which `fastmpc-measure hard-rows` writes the table of docs/measurements.md.
fn write_counts(hard_speed: bool, seed: u64, counts: &Counts) {
    let dir = fastmpc_tests::c::target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&dir).expect("create target/measurements");
    let file = dir.join(format!("hard-rows-{seed}.json"));
    let json = serde_json::json!({
        "family": if hard_speed { "hard polytopes and speed box" } else { "hard polytopes" },
        "seed": seed,
        "cases": counts.cases,
        "feasible": counts.feasible,
        "short_ok": counts.short_ok,
        "long_ok": counts.long_ok,
        "long_ok_at_optimum": counts.long_at_optimum,
        "continuation_at_optimum": counts.converged_at_optimum,
        "long_iterations": LONG_ITERATIONS,
        "long_kappa": LONG_KAPPA,
    });
    let text = serde_json::to_string_pretty(&json).expect("JSON");
    std::fs::write(&file, text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

/// Cases of a family: 40 in the long run (FASTMPC_FULL_TESTS=1, as CI and
/// `fastmpc-measure hard-rows` run it), the first 16 of the same seed
/// otherwise (each case is a long solve, a continuation and Clarabel).
fn family_size(test: &str) -> usize {
    if fastmpc_tests::full_tests(&format!("hard_rows::{test}"), "16 of its 40 cases") {
        40
    } else {
        16
    }
}

#[test]
fn hard_polytopes_ok_only_when_true_and_the_continuation_reaches_clarabel() {
    let counts = run_family(false, 17, family_size("hard_polytopes_ok_only_when_true"));
    // the family has both kinds (the test is not vacuous)
    assert!(
        4 * counts.feasible >= counts.cases && counts.feasible < counts.cases,
        "{} feasible",
        counts.feasible
    );
}

#[test]
fn hard_speed_box_and_polytopes_ok_only_when_true() {
    let counts = run_family(true, 1717, family_size("hard_speed_box_and_polytopes"));
    assert!(
        8 * counts.feasible >= counts.cases && counts.feasible < counts.cases,
        "{} feasible",
        counts.feasible
    );
}

/// The issue's repro: x0 inside the region [0.5, 1.5]^2, moving out along x.
#[test]
fn planar_repro_long_solve_reaches_clarabel_with_ok() {
    let problem = parse(&planar_hard(false));
    let text = params_json(
        [1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 1.0],
        &[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]],
        &[1.5, -0.5, 1.5, -0.5],
    );
    let params = parse_params(&problem, &text, "repro.json").expect("params");
    let clarabel = clarabel_solve(&export_qp(&problem, &params));
    assert!(clarabel.solved());
    assert!(
        (clarabel.objective - 824.10).abs() < 0.01,
        "Clarabel {}",
        clarabel.objective
    );
    let mut solver = ReferenceSolver::new(&problem);
    let status = solver.solve_with(&params, LONG_ITERATIONS, LONG_KAPPA);
    let j = export_qp(&problem, &params).objective_at(solver.z(), solver.slacks());
    assert_eq!(status.code, StatusCode::Ok, "{status:?}");
    assert!(violation(&problem, &params, &solver) <= 1e-6);
    assert!(
        (j - clarabel.objective).abs() <= 1e-4 * clarabel.objective,
        "objective {j} against Clarabel's {}",
        clarabel.objective
    );
    let px_max = solver
        .states()
        .iter()
        .map(|x| x[0])
        .fold(f64::MIN, f64::max);
    assert!(px_max <= 1.5, "p_x reaches {px_max}");
}

/// The emitted C of the hard planar specs against the interpreted
/// description, bit for bit: the family's solves warm-started one after the
/// other (a warm start that breaks a hard row of the next region), then each
/// cold after a reset, with the spec's iterations and a long solve; f64 and
/// f32. The codes are the interpreted ones, and every code the family meets
/// is compared.
#[test]
fn c_equals_the_interpreted_description_on_the_hard_family() {
    if !require("gcc", "the C half of the hard-row test") {
        return;
    }
    for (hard_speed, seed) in [(false, 17), (true, 1717)] {
        let text = planar_hard(hard_speed);
        let problem = parse(&text);
        let cases = family(&problem, seed, 16);
        let mut steps = Vec::new();
        for case in &cases {
            steps.push(Step::Solve {
                params: case.params.clone(),
                iterations: problem.settings.iterations as u32,
                step_by_step: false,
            });
        }
        for case in &cases {
            steps.push(Step::Reset);
            steps.push(Step::Solve {
                params: case.params.clone(),
                iterations: LONG_ITERATIONS as u32,
                step_by_step: false,
            });
        }
        for precision in [
            fastmpc_codegen::spec::problem::Precision::F64,
            fastmpc_codegen::spec::problem::Precision::F32,
        ] {
            let options = describe::Options {
                precision: Some(precision),
                ..Default::default()
            };
            let accepted = fastmpc_codegen::pipeline::parse(&text, "planar_hard.toml", options)
                .expect("the spec is accepted");
            let tag = format!("hard_rows_{}_{precision:?}", problem.name);
            let dir = scratch(TMP, &tag);
            let folder = dir.join(&problem.name);
            let config = fastmpc_codegen::emit::c::Config::new(format!("{}.toml", problem.name));
            accepted
                .write_c_folder(&config, &folder)
                .expect("the C is written");
            let binary = dir.join("harness");
            let real = harness_real(precision);
            compile_harness("gcc", &folder, &problem.name, &["-O2", real], &binary)
                .unwrap_or_else(|e| panic!("{e}"));
            let c = parse_answers(&run(&binary, None, &stdin_text(&problem, &steps)).unwrap());
            let interpreted = match precision {
                fastmpc_codegen::spec::problem::Precision::F32 => {
                    interpreted_answers_of::<f32>(&accepted.program, &problem, &steps)
                }
                _ => interpreted_answers_of::<f64>(&accepted.program, &problem, &steps),
            };
            assert_same_bits(&tag, &c, &interpreted);
            let codes: std::collections::BTreeSet<i32> = c
                .iter()
                .filter_map(|a| match a {
                    Answer::Solve(o) => Some(o.code),
                    Answer::Target(_) => None,
                })
                .collect();
            eprintln!("{tag}: codes met {codes:?}");
            assert!(
                codes.len() >= 2,
                "{tag}: the family meets one code only: {codes:?}"
            );
        }
    }
}
