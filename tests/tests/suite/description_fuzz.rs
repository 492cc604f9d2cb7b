//! The solver description on problems it was not written for: seeded random
//! specs (sizes, horizons down to 1, hard and soft boxes, fixed and run-time
//! bounds, polytopes, terminal equalities, full weights, input-rate form on
//! and off), interpreted iteration by iteration against the reference solver;
//! and the horizon-unrolled description against the looped one.

use fastmpc_codegen::describe::{self, Options, interp};
use fastmpc_codegen::reference::ReferenceSolver;
use fastmpc_codegen::{Problem, StructuredQp};
use fastmpc_tests::{random_params, seeded};
use rand::Rng;

fn matrix(rows: &[Vec<f64>]) -> String {
    let r: Vec<String> = rows
        .iter()
        .map(|row| {
            format!(
                "[{}]",
                row.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    format!("[{}]", r.join(", "))
}

/// A random but well-posed spec: a stable-ish discrete model, positive weights.
fn random_spec(rng: &mut impl Rng, case: usize) -> String {
    let n = rng.random_range(1..=4);
    let m = rng.random_range(1..=2);
    let horizon = rng.random_range(1..=6);
    let input_rate = rng.random_bool(0.5);
    let a: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if i == j {
                        0.9
                    } else if rng.random_bool(0.5) {
                        rng.random_range(-0.3..0.3)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    // s0 is directly actuated, so a terminal equality on it stays feasible.
    let b: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..m)
                .map(|j| {
                    if i == 0 && j == 0 {
                        1.0
                    } else if rng.random_bool(0.6) {
                        rng.random_range(-1.0..1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let nxa = n + if input_rate { m } else { 0 };
    let q: Vec<f64> = (0..nxa).map(|_| rng.random_range(0.1..2.0)).collect();
    let r: Vec<f64> = (0..m).map(|_| rng.random_range(0.1..2.0)).collect();
    let states: Vec<String> = (0..n).map(|i| format!("s{i}")).collect();
    let inputs: Vec<String> = (0..m).map(|j| format!("u{j}")).collect();
    let mut text = format!(
        "name = \"fuzz{case}\"\nhorizon = {horizon}\n\n[model]\nkind = \"discrete\"\na = {}\nb = {}\nstates = {:?}\ninputs = {:?}\ninput_rate = {input_rate}\n\n[cost]\nq = {q:?}\nr = {r:?}\n",
        matrix(&a),
        matrix(&b),
        states,
        inputs
    );
    if rng.random_bool(0.5) {
        // a full terminal weight: Qf = Q + v v'
        let v: Vec<f64> = (0..nxa).map(|_| rng.random_range(-0.5..0.5)).collect();
        let qf: Vec<Vec<f64>> = (0..nxa)
            .map(|i| {
                (0..nxa)
                    .map(|j| v[i] * v[j] + if i == j { q[i] } else { 0.0 })
                    .collect()
            })
            .collect();
        text += &format!("qf = {}\n", matrix(&qf));
    }
    let soft = |rng: &mut dyn rand::RngCore| {
        if rng.random_bool(0.5) {
            "soft = { rho1 = 50.0, rho2 = 100.0 }\n"
        } else {
            ""
        }
    };
    for s in &states {
        if rng.random_bool(0.6) {
            let bound = if rng.random_bool(0.3) {
                "\"runtime\"".to_string()
            } else {
                format!("{:?}", rng.random_range(2.0..4.0))
            };
            text += &format!(
                "\n[[boxes]]\non = \"{s}\"\nlower = {}\nupper = {bound}\n{}",
                if bound.contains("runtime") {
                    bound.clone()
                } else {
                    format!("-{bound}")
                },
                soft(rng)
            );
        }
    }
    for u in &inputs {
        if rng.random_bool(0.7) {
            let name = if input_rate && rng.random_bool(0.5) {
                format!("d{u}")
            } else {
                u.clone()
            };
            text += &format!("\n[[boxes]]\non = \"{name}\"\nlower = -3.0\nupper = 3.0\n");
        }
    }
    if n >= 2 && rng.random_bool(0.4) {
        text += &format!(
            "\n[[polytopes]]\non = [\"s0\", \"s1\"]\nrows = {}\nsoft = {{ rho1 = 50.0, rho2 = 100.0 }}\n",
            rng.random_range(1..=3)
        );
    }
    if rng.random_bool(0.4) {
        text += "\n[[terminal]]\non = \"s0\"\nvalue = 0.0\n";
    }
    text
}

fn flat(machine: &interp::Machine, program: &describe::Program, problem: &Problem) -> Vec<f64> {
    let l = &program.layout;
    let (x, du) = (&machine.arrays[l.x.0], &machine.arrays[l.du.0]);
    let mut z = Vec::new();
    for k in 0..problem.horizon {
        z.extend_from_slice(&du[k]);
        z.extend_from_slice(&x[k + 1]);
    }
    z
}

#[test]
fn random_specs_interpreted_match_the_reference() {
    let mut rng = seeded(2024);
    let mut checked = 0;
    for case in 0..120 {
        let text = random_spec(&mut rng, case);
        let problem = fastmpc_codegen::spec::parse(&text, "fuzz.toml")
            .unwrap_or_else(|e| panic!("case {case}: {e}\n{text}"));
        let program = describe::describe(&problem, Options::default())
            .unwrap_or_else(|e| panic!("case {case}: {e}\n{text}"));
        let unrolled = describe::describe(
            &problem,
            Options {
                unroll_horizon: true,
                ..Options::default()
            },
        )
        .expect("describes");
        for instance in 0..3 {
            let params = random_params(&problem, &mut rng);
            let qp = StructuredQp::new(&problem, &params);
            let pv = interp::param_values(&problem, &params);
            let mut reference = ReferenceSolver::new(&problem);
            let mut looped = interp::Machine::new(&program).expect("a valid description");
            let mut flat_unrolled = interp::Machine::new(&unrolled).expect("a valid description");
            reference.start(&params);
            looped.run(&program, program.layout.start, &pv, 0);
            flat_unrolled.run(&unrolled, unrolled.layout.start, &pv, 0);
            for it in 0..=problem.settings.iterations {
                if it > 0 {
                    reference.iterate(&qp);
                    looped.run(&program, program.layout.iterate, &pv, 0);
                    flat_unrolled.run(&unrolled, unrolled.layout.iterate, &pv, 0);
                }
                let z = flat(&looped, &program, &problem);
                let zr = reference.z().as_slice();
                let scale = zr.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let err = z
                    .iter()
                    .zip(zr)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                assert!(
                    err <= 1e-9 * scale,
                    "case {case} instance {instance} iteration {it}: |z - z_ref| = {err:.3e}\n{text}"
                );
                assert_eq!(
                    z,
                    flat(&flat_unrolled, &unrolled, &problem),
                    "case {case}: unrolled differs from looped\n{text}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000);
}
