//! tinympc-rs 0.2 on the emulated Cortex-M4F beside our f32 Crazyflie
//! solver, in the same firmware and on the same loop.

use super::*;

/// The spec tinympc-rs is counted on: the Crazyflie T = 10 problem it ships
/// with (its examples/quadrotor.rs, our generated/models/crazyflie.toml).
pub(super) const TINYMPC_MODEL: &str = "crazyflie";
/// tinympc-rs's ADMM penalty on it: the host bench's `QUADROTOR_RHO`
/// (runtime/bench/src/solvers/tinympc.rs says why 100, not its example's 1).
pub(super) const TINYMPC_RHO: f64 = 100.0;
/// The iteration settings counted: its defaults (`None`: at most 50, the
/// tolerances 1e-2 checked every 5) and fixed counts (tolerances 0). 500
/// iterations of 13 solves are about 170 M instructions, well inside the
/// emulator's time.
pub(super) const TINYMPC_SETTINGS: [Option<u32>; 3] = [None, Some(100), Some(500)];
/// Its defaults' most iterations (`Solver::new`'s `max_iter`) and the
/// iterations between its convergence checks (`do_check`).
pub(super) const TINYMPC_MAX_ITERATIONS: u32 = 50;
pub(super) const TINYMPC_CHECK_EVERY: u32 = 5;
/// The hard rows our f32 solver's plans must hold: the f32 rounding of the
/// boxes' bounds and of the plan, well under any real violation.
pub(super) const HARD_ROW_TOLERANCE: f64 = 1e-5;

/// The largest violation of the spec's hard rows (every stage's, as
/// [`fastmpc_codegen::StructuredQp`] builds them from `params`) by the plan
/// `z = (du(0), x(1), du(1), ..., x(T))`; NaN counts as infinite. This is the
/// host's own check, independent of the firmware's.
pub(super) fn hard_row_violation(
    problem: &fastmpc_codegen::Problem,
    params: &fastmpc_codegen::Params,
    z: &[f64],
) -> f64 {
    let qp = fastmpc_codegen::StructuredQp::new(problem, params);
    let mut worst: f64 = 0.0;
    for (k, stage) in qp.stages.iter().enumerate() {
        let block = &z[problem.stage_offset(k)..][..problem.stage_vars(k).len()];
        for row in stage.rows.iter().filter(|row| row.soft.is_none()) {
            let lhs: f64 = row.a.iter().zip(block).map(|(a, z)| a * z).sum();
            let excess = lhs - row.rhs;
            worst = worst.max(if excess.is_nan() {
                f64::INFINITY
            } else {
                excess
            });
        }
    }
    worst
}

/// z from the inputs u(0..T-1) and the states x(1..T) of a plan.
pub(super) fn plan_z(
    problem: &fastmpc_codegen::Problem,
    inputs: &[f64],
    states: &[f64],
) -> Vec<f64> {
    let (nx, nu) = (problem.nx(), problem.nu());
    let mut z = Vec::with_capacity(problem.nz());
    for k in 0..problem.horizon {
        z.extend_from_slice(&inputs[k * nu..][..nu]);
        z.extend_from_slice(&states[k * nx..][..nx]);
    }
    assert_eq!(z.len(), problem.nz(), "a plan of u(0..T-1) and x(1..T)");
    z
}

/// The per-variable boxes of the spec's hard rows, `(lower, upper)` of the
/// states (stage 1's rows on x(1)) and of the inputs (stage 0's on u(0)),
/// the same at every stage; a row a box cannot hold fails the test.
pub(super) fn tinympc_boxes(
    problem: &fastmpc_codegen::Problem,
    params: &fastmpc_codegen::Params,
) -> [Vec<f64>; 4] {
    let (nx, nu) = (problem.nx(), problem.nu());
    let qp = fastmpc_codegen::StructuredQp::new(problem, params);
    let mut x = (vec![f64::NEG_INFINITY; nx], vec![f64::INFINITY; nx]);
    let mut u = (vec![f64::NEG_INFINITY; nu], vec![f64::INFINITY; nu]);
    let mut tighten = |stage: usize, states: bool| {
        for row in &qp.stages[stage].rows {
            assert!(row.soft.is_none(), "tinympc-rs: its boxes are hard");
            let terms: Vec<(usize, f64)> = row
                .a
                .iter()
                .enumerate()
                .filter(|(_, a)| **a != 0.0)
                .map(|(i, a)| (i, *a))
                .collect();
            let [(i, c)] = terms[..] else {
                panic!("tinympc-rs: a row of stage {stage} is not a box on one variable");
            };
            let (bounds, i) = match (states, i < nx) {
                (true, true) => (&mut x, i),
                // Stage 1's rows on u(1) repeat stage 0's.
                (true, false) => continue,
                (false, _) => (&mut u, i),
            };
            if c > 0.0 {
                bounds.1[i] = bounds.1[i].min(row.rhs / c);
            } else {
                bounds.0[i] = bounds.0[i].max(row.rhs / c);
            }
        }
    };
    tighten(1, true);
    tighten(0, false);
    [x.0, x.1, u.0, u.1]
}

pub(super) fn hex(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

pub(super) fn unhex(word: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(word, 16).unwrap_or_else(|e| panic!("{word:?}: {e}")))
}

/// One tinympc-rs solve as the firmware answered it.
pub(super) struct TinySolve {
    instructions: u64,
    iterations: u32,
    converged: bool,
    /// The firmware's own violation of its boxes, in f32.
    device_violation: f64,
    inputs: Vec<f64>,
    states: Vec<f64>,
}

/// The firmware's answers to the tinympc commands: the calibration ticks,
/// the Riccati cache's instructions, the solves in order.
pub(super) fn parse_tinympc(
    stdout: &str,
    problem: &fastmpc_codegen::Problem,
) -> (Vec<u64>, u64, Vec<TinySolve>) {
    let (nx, nu, t) = (problem.nx(), problem.nu(), problem.horizon);
    let (mut calibrations, mut cache, mut solves) = (Vec::new(), None, Vec::new());
    for line in stdout.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["K", ticks] => calibrations.push(ticks.parse().expect("K ticks")),
            ["P", ticks] => {
                cache = Some(ticks.parse::<u64>().expect("P ticks") * INSTRUCTIONS_PER_TICK)
            }
            ["C", ticks, iterations, converged, violation, plan @ ..] => {
                assert_eq!(plan.len(), t * (nu + nx), "a plan's values in {line:?}");
                let plan: Vec<f64> = plan.iter().map(|w| unhex(w)).collect();
                solves.push(TinySolve {
                    instructions: ticks.parse::<u64>().expect("C ticks") * INSTRUCTIONS_PER_TICK,
                    iterations: iterations.parse().expect("C iterations"),
                    converged: *converged == "1",
                    device_violation: unhex(violation),
                    inputs: plan[..t * nu].to_vec(),
                    states: plan[t * nu..].to_vec(),
                });
            }
            _ => panic!("unexpected tinympc line {line:?}"),
        }
    }
    (calibrations, cache.expect("a P line"), solves)
}

/// `(mean, max)` of the warm solves (the first of each loop, cold, left out).
pub(super) fn warm_mean_max(values: impl Iterator<Item = u64>) -> (f64, u64) {
    let warm: Vec<u64> = values.skip(1).collect();
    (
        warm.iter().sum::<u64>() as f64 / warm.len() as f64,
        *warm.iter().max().expect("warm solves"),
    )
}

/// tinympc-rs 0.2 on the emulated Cortex-M4F beside our f32 Rust solver of
/// the same Crazyflie problem (T = 10), both in the same firmware build and
/// counted the same way (SysTick ticks inside the solve alone) on the same
/// closed loop: its own defaults and fixed iteration counts, with each
/// plan's largest violation of the spec's hard rows. Checks that our plans
/// hold every hard row, that the firmware's violation of tinympc-rs's plans
/// is the host's independent one, that every count is positive and every
/// solve ran the iterations its setting allows; reports the instructions
/// and their ratio to ours (no timing is asserted). Writes
/// `target/measurements/m4f-tinympc.json`, its own file: its rows (a
/// foreign solver, iteration settings, violations) are not the per-build
/// rows of `m4f-<language>-<precision>.json`, and each test writes its own.
pub(super) fn tinympc_beside_ours() {
    if !(require(QEMU, "tinympc-rs on the Cortex-M4F under qemu")
        && rust_target_installed(RUST_TARGET, "the Rust firmware"))
    {
        return;
    }
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "m4f-tinympc");
    let (elf, _) = build_rust_firmware("tinympc");
    let problem = load_model(TINYMPC_MODEL);
    let (nx, nu, t) = (problem.nx(), problem.nu(), problem.horizon);
    assert_eq!(
        (nx, nu, t),
        (12, 4, 10),
        "tests/m4f/rust/src/tinympc.rs is built for the Crazyflie at T = 10"
    );
    let params = counted_loop(&problem);

    // Ours: its count (as `count_instructions` makes it for the table) and
    // its plans on the same loop.
    let ours = Firmware::Rust(&elf, Precision::F32);
    let count = count_instructions(ours, &dir, TINYMPC_MODEL);
    let iterations = problem.settings.iterations as u32;
    let steps: Vec<Step> = params
        .iter()
        .map(|p| Step::Solve {
            params: p.clone(),
            iterations,
            step_by_step: false,
        })
        .collect();
    let file = input_file(
        dir.as_path(),
        "ours-plans.txt",
        &stdin_text(&problem, &steps),
    );
    let answers = parse_answers(
        &ours
            .run(TINYMPC_MODEL, &file, false)
            .unwrap_or_else(|e| panic!("{e}")),
    );
    assert_eq!(answers.len(), params.len(), "our plans");
    let mut ours_violation: f64 = 0.0;
    for (step, (answer, p)) in answers.iter().zip(&params).enumerate() {
        let Answer::Solve(outcome) = answer else {
            panic!("step {step}: not a solve's answer");
        };
        // Residuals and gap bound (4), the first input, then the plan.
        let inputs = &outcome.values[4 + nu..][..t * nu];
        let states = &outcome.values[4 + nu + t * nu..][..t * nx];
        let v = hard_row_violation(&problem, p, &plan_z(&problem, inputs, states));
        assert!(
            v <= HARD_ROW_TOLERANCE,
            "our f32 {TINYMPC_MODEL} at step {step}: a hard row broken by {v:.3e}"
        );
        ours_violation = ours_violation.max(v);
    }

    // tinympc-rs: the spec's model, weights and boxes, each setting from a
    // cold start on the same loop.
    let [x_lower, x_upper, u_lower, u_upper] = tinympc_boxes(&problem, &params[0]);
    for p in &params[1..] {
        assert_eq!(
            tinympc_boxes(&problem, p),
            [
                x_lower.clone(),
                x_upper.clone(),
                u_lower.clone(),
                u_upper.clone()
            ],
            "the boxes do not move along the loop"
        );
    }
    let mut text = String::from("K\nP");
    let matrices = [&problem.model.a, &problem.model.b, &problem.q, &problem.r];
    let numbers =
        std::iter::once(TINYMPC_RHO)
            .chain(matrices.into_iter().flat_map(|m| {
                (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)]))
            }))
            .chain(
                [&x_lower, &x_upper, &u_lower, &u_upper]
                    .into_iter()
                    .flatten()
                    .copied(),
            );
    for v in numbers {
        text.push(' ');
        text.push_str(&hex(v));
    }
    text.push('\n');
    for setting in TINYMPC_SETTINGS {
        match setting {
            None => text.push_str("R default\n"),
            Some(n) => text.push_str(&format!("R {n}\n")),
        }
        for p in &params {
            text.push('S');
            for v in p.x0.iter().chain(p.target.iter()) {
                text.push(' ');
                text.push_str(&hex(*v));
            }
            text.push('\n');
        }
    }
    text.push_str("K\n");
    let file = input_file(dir.as_path(), "tinympc.txt", &text);
    let stdout = qemu(&elf, &["tinympc", file.as_str()]).unwrap_or_else(|e| panic!("{e}"));
    let (calibrations, cache_instructions, solves) = parse_tinympc(&stdout, &problem);
    let expected = CALIBRATION_INSTRUCTIONS / INSTRUCTIONS_PER_TICK;
    assert!(
        calibrations.len() == 2
            && calibrations
                .iter()
                .all(|c| (expected..=expected + 1).contains(c)),
        "tinympc: SysTick ticks of the calibration loops {calibrations:?}, expected {expected}"
    );
    assert!(
        cache_instructions > 0,
        "the Riccati cache took no instructions"
    );
    assert_eq!(
        solves.len(),
        TINYMPC_SETTINGS.len() * params.len(),
        "tinympc solves"
    );

    println!(
        "| solver (`{TINYMPC_MODEL}`, f32, Cortex-M4F) | iterations (mean, max) | instructions per solve (mean, max) | over ours | largest hard-row violation |"
    );
    println!("|---|---:|---:|---:|---:|");
    println!(
        "| ours (Rust, {iterations} Newton iterations) | {iterations}, {iterations} | {:.0}, {} | 1.00 | {ours_violation:.1e} |",
        count.mean, count.max
    );
    let mut rows = Vec::new();
    for (setting, solves) in TINYMPC_SETTINGS.iter().zip(solves.chunks(params.len())) {
        let label = match setting {
            None => "tinympc-rs 0.2 (defaults)".to_string(),
            Some(n) => format!("tinympc-rs 0.2 ({n} iterations)"),
        };
        let mut violation: f64 = 0.0;
        for (step, (s, p)) in solves.iter().zip(&params).enumerate() {
            assert!(
                s.instructions > 0,
                "{label} at step {step}: no instructions counted"
            );
            match setting {
                Some(n) => assert!(
                    s.iterations == *n && !s.converged,
                    "{label} at step {step}: {} iterations (converged: {}), set to exactly {n}",
                    s.iterations,
                    s.converged
                ),
                // It checks before counting the iteration: it stops after
                // 1, 6, 11, ... or at the most.
                None => assert!(
                    if s.converged {
                        s.iterations % TINYMPC_CHECK_EVERY == 1
                            && s.iterations <= TINYMPC_MAX_ITERATIONS
                    } else {
                        s.iterations == TINYMPC_MAX_ITERATIONS
                    },
                    "{label} at step {step}: {} iterations (converged: {})",
                    s.iterations,
                    s.converged
                ),
            }
            let host = hard_row_violation(&problem, p, &plan_z(&problem, &s.inputs, &s.states));
            let device = s.device_violation;
            assert!(
                host.is_finite() && (host.max(0.0) - device).abs() <= 1e-6 * (1.0 + host.abs()),
                "{label} at step {step}: the host's violation {host:e} of the spec's hard rows, \
                 the firmware's of its boxes {device:e}"
            );
            violation = violation.max(host);
        }
        let (mean, max) = warm_mean_max(solves.iter().map(|s| s.instructions));
        let (iterations_mean, iterations_max) =
            warm_mean_max(solves.iter().map(|s| u64::from(s.iterations)));
        let ratio = mean / count.mean;
        println!(
            "| {label} | {iterations_mean:.1}, {iterations_max} | {mean:.0}, {max} | {ratio:.2} | {violation:.1e} |"
        );
        rows.push(serde_json::json!({
            "solver": label,
            "max_iterations": setting.unwrap_or(TINYMPC_MAX_ITERATIONS),
            "fixed_iterations": setting.is_some(),
            "mean_iterations": iterations_mean,
            "max_iterations_run": iterations_max,
            "mean_instructions": mean,
            "max_instructions": max,
            "ratio_to_ours": ratio,
            "max_hard_row_violation": violation,
        }));
    }
    println!(
        "(the Riccati cache on the device at boot: {cache_instructions} instructions, not counted)"
    );

    let out = target_dir(env!("CARGO_TARGET_TMPDIR")).join("measurements");
    std::fs::create_dir_all(&out).expect("create target/measurements");
    let file = out.join("m4f-tinympc.json");
    let json = serde_json::json!({
        "comparison": "tinympc-rs",
        "model": TINYMPC_MODEL,
        "precision": "f32",
        "options": "cargo build --release (opt-level 3)",
        "machine": "qemu-system-arm -M mps2-an386 -icount shift=0",
        "counted_steps": COUNTED_STEPS,
        "rho": TINYMPC_RHO,
        "riccati_cache_instructions": cache_instructions,
        "ours": {
            "solver": format!("{TINYMPC_MODEL}_f32"),
            "iterations": iterations,
            "mean_instructions": count.mean,
            "max_instructions": count.max,
            "max_hard_row_violation": ours_violation,
        },
        "rows": rows,
    });
    let text = serde_json::to_string_pretty(&json).expect("JSON");
    std::fs::write(&file, text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

#[test]
pub(super) fn tinympc_rs_on_cortex_m4f_beside_ours_is_counted() {
    if !fastmpc_tests::firmware_studies() {
        return;
    }
    tinympc_beside_ours();
}
