//! What the C tests (`c_equivalence`, `c_cross`) share: emit a shipped
//! model's C, compile it with `tests/c/harness.c`, drive the harness through
//! stdin and stdout, and compute the same answers with the generated Rust.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::{model_path, random_params, seeded};
use fastmpc_codegen::describe::interp::param_values;
use fastmpc_codegen::emit::c;
use fastmpc_codegen::{Params, Problem, pipeline};
use nalgebra::DVector;
use rand::Rng;

/// The warning flags (with -Werror) and no FMA contraction.
pub const STRICT: [&str; 8] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wconversion",
    "-ffp-contract=off",
];

/// A scratch folder `c-<tag>` under `tmp`, emptied. `tmp` is the test's
/// `env!("CARGO_TARGET_TMPDIR")` (cargo sets it for integration tests only,
/// so this library cannot name it itself).
pub fn scratch(tmp: &str, tag: &str) -> PathBuf {
    let dir = Path::new(tmp).join(format!("c-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create a scratch folder");
    dir
}

/// Emit the C folder of a shipped model into `dir/<name>/` as the CLI does.
pub fn emit_model(name: &str, dir: &Path) -> PathBuf {
    emit_model_with(name, dir, Default::default())
}

/// [`emit_model`] with description `options` (e.g. every dense block on
/// loop kernels).
pub fn emit_model_with(
    name: &str,
    dir: &Path,
    options: fastmpc_codegen::describe::Options,
) -> PathBuf {
    let folder = dir.join(name);
    pipeline::load(model_path(name), options)
        .and_then(|model| model.write_c_folder(&c::Config::new(format!("{name}.toml")), &folder))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    folder
}

/// Compile the harness with the solver of `folder` into `out`.
pub fn compile_harness(
    compiler: &str,
    folder: &Path,
    name: &str,
    flags: &[&str],
    out: &Path,
) -> Result<(), String> {
    let harness = Path::new(env!("CARGO_MANIFEST_DIR")).join("c/harness.c");
    let mut command = Command::new(compiler);
    command
        .args(STRICT)
        .args(flags)
        .arg(format!("-DMODEL={name}"))
        .arg(format!("-DMODEL_UPPER={}", name.to_ascii_uppercase()))
        .arg(format!("-DMODEL_HEADER=\"{name}.h\""))
        .arg("-I")
        .arg(folder)
        .arg(&harness)
        .arg(folder.join(format!("{name}.c")))
        .arg("-lm")
        .arg("-o")
        .arg(out);
    let output = command
        .output()
        .map_err(|e| format!("cannot run {compiler}: {e}"))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "{compiler} {flags:?} on {name} ({}):\n{stderr}",
            output.status
        ));
    }
    Ok(())
}

/// Run `binary` (under `runner`, e.g. qemu, when given) with `input` on
/// stdin; its stdout, or an error naming the exit status and stderr. Any
/// output on stderr (a sanitizer report) is an error too.
pub fn run(binary: &Path, runner: Option<&str>, input: &str) -> Result<String, String> {
    let mut command = match runner {
        Some(r) => {
            let mut c = Command::new(r);
            c.arg(binary);
            c
        }
        None => Command::new(binary),
    };
    let mut child = command
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", binary.display()))?;
    let mut stdin = child.stdin.take().expect("piped stdin");
    let text = input.to_string();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let output = child
        .wait_with_output()
        .map_err(|e| format!("{}: {e}", binary.display()))?;
    writer
        .join()
        .expect("the stdin writer")
        .map_err(|e| format!("writing to {}: {e}", binary.display()))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !stderr.trim().is_empty() {
        return Err(format!(
            "{} exited with {}:\n{stderr}",
            binary.display(),
            output.status
        ));
    }
    Ok(String::from_utf8(output.stdout).expect("the harness prints ASCII"))
}

/// Whether `tool` runs. When it does not, say so in one line, and fail in CI
/// (`CI=true`) so a green CI means the run happened.
pub fn require(tool: &str, what: &str) -> bool {
    let found = Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        let line = format!("{tool} not found: skipping {what}");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{line} (CI=true: the tool must be installed, see .ci/run)");
        }
        println!("{line}");
    }
    found
}

// ---- the protocol -----------------------------------------------------------

/// One command for the harness (and the generated Rust).
#[derive(Debug, Clone)]
pub enum Step {
    Reset,
    /// `solve_iterations` (or start, iterate, finish when `step_by_step`).
    Solve {
        params: Params,
        iterations: u32,
        step_by_step: bool,
    },
    Target {
        setpoint: Vec<f64>,
        w: Vec<f64>,
    },
}

/// An answer: a solve's status and values, or a target state.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    Solve(Outcome),
    Target(Vec<f64>),
}

/// The status of a solve and everything the accessors return.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub iterations: u32,
    pub code: i32,
    pub capped: bool,
    pub finite: bool,
    /// Residuals (primal, dual, start), gap bound, first input, inputs,
    /// states, multipliers, terminal multipliers, slacks.
    pub values: Vec<f64>,
}

fn hex(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

fn unhex(word: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(word, 16).unwrap_or_else(|e| panic!("{word:?}: {e}")))
}

/// The harness's stdin for `steps`.
pub fn stdin_text(problem: &Problem, steps: &[Step]) -> String {
    let mut text = String::new();
    for step in steps {
        match step {
            Step::Reset => text.push_str("R\n"),
            Step::Solve {
                params,
                iterations,
                step_by_step,
            } => {
                text.push(if *step_by_step { 'I' } else { 'S' });
                text.push_str(&format!(" {iterations}"));
                for v in param_values(problem, params).iter().flatten() {
                    text.push(' ');
                    text.push_str(&hex(*v));
                }
                text.push('\n');
            }
            Step::Target { setpoint, w } => {
                text.push('T');
                for v in setpoint.iter().chain(w) {
                    text.push(' ');
                    text.push_str(&hex(*v));
                }
                text.push('\n');
            }
        }
    }
    text
}

/// The answers in the harness's stdout.
pub fn parse_answers(stdout: &str) -> Vec<Answer> {
    stdout
        .lines()
        .map(|line| {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("X") => {
                    let mut int = || -> i64 {
                        words
                            .next()
                            .and_then(|w| w.parse().ok())
                            .unwrap_or_else(|| panic!("bad result line {line:?}"))
                    };
                    let (iterations, code, capped, finite) = (int(), int(), int(), int());
                    Answer::Solve(Outcome {
                        iterations: iterations as u32,
                        code: code as i32,
                        capped: capped != 0,
                        finite: finite != 0,
                        values: words.map(unhex).collect(),
                    })
                }
                Some("T") => Answer::Target(words.map(unhex).collect()),
                _ => panic!("unexpected harness line {line:?}"),
            }
        })
        .collect()
}

/// Words of the one answer line to a query (`N`, `B`, `D`) after its letter.
pub fn query(binary: &Path, runner: Option<&str>, letter: &str) -> Vec<String> {
    let out = run(binary, runner, &format!("{letter}\n")).unwrap_or_else(|e| panic!("{e}"));
    let mut words = out.split_whitespace().map(str::to_string);
    assert_eq!(words.next().as_deref(), Some(letter), "answer to {letter}");
    words.collect()
}

/// `query` of `D` as numbers.
pub fn query_doubles(binary: &Path, runner: Option<&str>, letter: &str) -> Vec<f64> {
    query(binary, runner, letter)
        .iter()
        .map(|w| unhex(w))
        .collect()
}

/// A seeded session over `instances` random instances: a reset every tenth,
/// mostly `solve` with the spec's iterations, some step by step, some with
/// 0 or a few iterations, some over the cap (when `long`), and a target
/// state query every twentieth.
pub fn session(problem: &Problem, seed: u64, instances: usize, long: bool) -> Vec<Step> {
    let mut rng = seeded(seed);
    let default = problem.settings.iterations as u32;
    let mut steps = Vec::new();
    for i in 0..instances {
        if i % 10 == 0 {
            steps.push(Step::Reset);
        }
        let params = random_params(problem, &mut rng);
        let iterations = match i % 25 {
            7 => 0,
            11 => rng.random_range(1..=12),
            19 if long => 120,
            _ => default,
        };
        steps.push(Step::Solve {
            params,
            iterations,
            step_by_step: i % 5 == 3 && iterations <= 12,
        });
        if i % 20 == 5 {
            let out = &problem.model.c * DVector::from_fn(problem.nx(), |_, _| rng.random());
            steps.push(Step::Target {
                setpoint: out
                    .iter()
                    .map(|y| y + rng.random_range(-2.0..=2.0))
                    .collect(),
                w: (0..problem.nx())
                    .map(|_| 0.01 * rng.random_range(-1.0..=1.0))
                    .collect(),
            });
        }
    }
    steps
}

/// Where `c` and `rust` first differ in any bit (both NaN counting as equal).
pub fn bit_difference(c: &[Answer], rust: &[Answer]) -> Option<String> {
    if c.len() != rust.len() {
        return Some(format!("{} answers vs {}", c.len(), rust.len()));
    }
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    for (i, (a, b)) in c.iter().zip(rust).enumerate() {
        let (va, vb) = match (a, b) {
            (Answer::Solve(x), Answer::Solve(y)) => {
                let (sx, sy) = (
                    (x.iterations, x.code, x.capped, x.finite),
                    (y.iterations, y.code, y.capped, y.finite),
                );
                if sx != sy {
                    return Some(format!(
                        "answer {i}: (iterations, code, capped, finite) {sx:?} vs {sy:?}"
                    ));
                }
                (&x.values, &y.values)
            }
            (Answer::Target(x), Answer::Target(y)) => (x, y),
            _ => return Some(format!("answer {i}: {a:?} vs {b:?}")),
        };
        if va.len() != vb.len() {
            return Some(format!("answer {i}: {} values vs {}", va.len(), vb.len()));
        }
        if let Some(j) = (0..va.len()).find(|&j| !same(va[j], vb[j])) {
            return Some(format!(
                "answer {i}: value {j} differs: {:e} vs {:e}",
                va[j], vb[j]
            ));
        }
    }
    None
}

/// Bit for bit, C against Rust.
pub fn assert_same_bits(what: &str, c: &[Answer], rust: &[Answer]) {
    if let Some(difference) = bit_difference(c, rust) {
        panic!("{what}: C vs Rust: {difference}");
    }
}

/// Equal to `tol` relative to `max(1, max |reference|)` per answer; the
/// largest such difference found.
pub fn assert_close(what: &str, got: &[Answer], reference: &[Answer], tol: f64) -> f64 {
    assert_eq!(got.len(), reference.len(), "{what}: number of answers");
    let mut worst = 0.0f64;
    for (i, (a, b)) in got.iter().zip(reference).enumerate() {
        let (va, vb) = match (a, b) {
            (Answer::Solve(x), Answer::Solve(y)) => {
                assert_eq!(
                    (x.iterations, x.capped, x.finite),
                    (y.iterations, y.capped, y.finite),
                    "{what}: answer {i}: (iterations, capped, finite)"
                );
                (&x.values, &y.values)
            }
            (Answer::Target(x), Answer::Target(y)) => (x, y),
            _ => panic!("{what}: answer {i}: {a:?} vs {b:?}"),
        };
        assert_eq!(va.len(), vb.len(), "{what}: answer {i}: values");
        let scale = vb.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let err = va
            .iter()
            .zip(vb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale;
        assert!(
            err <= tol,
            "{what}: answer {i}: relative difference {err:.3e} > {tol:.0e}"
        );
        worst = worst.max(err);
    }
    worst
}

// ---- the generated Rust ---------------------------------------------------

/// The generated Rust solver of one model behind the protocol.
pub trait RustModel {
    fn answer(&mut self, problem: &Problem, step: &Step) -> Option<Answer>;
    fn bound_names(&self) -> Vec<String>;
    fn workspace_bytes(&self) -> usize;
}

macro_rules! rust_model {
    ($m:ident, $path:path, |$g:ident, $problem:ident, $p:ident| $polytopes:block) => {
        mod $m {
            use super::{Answer, Outcome, Step};
            use fastmpc_codegen::{Params, Problem};
            use $path as generated;

            pub struct Model(pub Box<generated::Solver>);

            fn params($problem: &Problem, $p: &Params) -> generated::Params {
                let mut $g = generated::Params::zeroed();
                $g.x0.copy_from_slice($p.x0.as_slice());
                $g.w.copy_from_slice($p.w.as_slice());
                $g.target.copy_from_slice($p.target.as_slice());
                for (slot, field) in $g.bounds_mut().into_iter().enumerate() {
                    *field = $p.bounds[slot];
                }
                $polytopes
                $g
            }

            impl super::RustModel for Model {
                fn answer(&mut self, problem: &Problem, step: &Step) -> Option<Answer> {
                    let s = &mut self.0;
                    match step {
                        Step::Reset => {
                            s.reset();
                            None
                        }
                        Step::Solve {
                            params: p,
                            iterations,
                            step_by_step,
                        } => {
                            let g = params(problem, p);
                            let status = if *step_by_step {
                                s.start(&g);
                                for _ in 0..*iterations {
                                    s.iterate(&g);
                                }
                                s.finish(&g);
                                s.status()
                            } else {
                                s.solve_with_iterations(&g, *iterations as usize)
                            };
                            let mut values = vec![
                                status.primal_residual,
                                status.dual_residual,
                                status.start_residual,
                                status.gap_bound,
                            ];
                            values.extend(s.first_input());
                            values.extend(s.inputs().iter().flatten());
                            values.extend(s.states().iter().flatten());
                            values.extend(s.multipliers().iter().flatten());
                            values.extend(s.terminal_multipliers());
                            values.extend(s.slacks().iter().flatten());
                            let code = status.code as i32;
                            Some(Answer::Solve(Outcome {
                                iterations: status.iterations,
                                code,
                                capped: status.line_search_capped,
                                finite: status.finite,
                                values,
                            }))
                        }
                        Step::Target { setpoint, w } => {
                            let xs = generated::target_state(
                                setpoint.as_slice().try_into().expect("NY setpoint"),
                                w.as_slice().try_into().expect("NX w"),
                            );
                            Some(Answer::Target(xs.to_vec()))
                        }
                    }
                }

                fn bound_names(&self) -> Vec<String> {
                    generated::BOUND_NAMES.iter().map(|s| s.to_string()).collect()
                }

                fn workspace_bytes(&self) -> usize {
                    generated::WORKSPACE_BYTES
                }
            }
        }
    };
}

rust_model!(
    ardrone_axis,
    fastmpc_generated::ardrone_axis,
    |g, problem, p| {
        let _ = (problem, &mut g);
    }
);
rust_model!(masses, fastmpc_generated::masses, |g, problem, p| {
    let _ = (problem, &mut g);
});
rust_model!(crazyflie, fastmpc_generated::crazyflie, |g, problem, p| {
    let _ = (problem, &mut g);
});
rust_model!(
    crazyflie_t20,
    fastmpc_generated::crazyflie_t20,
    |g, problem, p| {
        let _ = (problem, &mut g);
    }
);
rust_model!(
    ardrone_planar,
    fastmpc_generated::ardrone_planar,
    |g, problem, p| {
        let group = &problem.polytopes[0];
        for (k, stage) in p.polytopes[0].iter().enumerate() {
            for r in 0..group.rows {
                for c in 0..group.states.len() {
                    g.polytope0_a[k][r][c] = stage.a[(r, c)];
                }
                g.polytope0_b[k][r] = stage.b[r];
            }
        }
    }
);
// The planar model with every dense block on loop kernels (tests/build.rs).
rust_model!(
    ardrone_planar_kernels,
    crate::kernel_models::ardrone_planar_kernels,
    |g, problem, p| {
        let group = &problem.polytopes[0];
        for (k, stage) in p.polytopes[0].iter().enumerate() {
            for r in 0..group.rows {
                for c in 0..group.states.len() {
                    g.polytope0_a[k][r][c] = stage.a[(r, c)];
                }
                g.polytope0_b[k][r] = stage.b[r];
            }
        }
    }
);

/// The generated Rust of a shipped model (a fresh, boxed workspace).
pub fn rust_model(name: &str) -> Box<dyn RustModel> {
    match name {
        "ardrone_axis" => Box::new(ardrone_axis::Model(Box::new(
            fastmpc_generated::ardrone_axis::Solver::new(),
        ))),
        "ardrone_planar" => Box::new(ardrone_planar::Model(Box::new(
            fastmpc_generated::ardrone_planar::Solver::new(),
        ))),
        "masses" => Box::new(masses::Model(Box::new(
            fastmpc_generated::masses::Solver::new(),
        ))),
        "crazyflie" => Box::new(crazyflie::Model(Box::new(
            fastmpc_generated::crazyflie::Solver::new(),
        ))),
        "crazyflie_t20" => Box::new(crazyflie_t20::Model(Box::new(
            fastmpc_generated::crazyflie_t20::Solver::new(),
        ))),
        "ardrone_planar_kernels" => Box::new(ardrone_planar_kernels::Model(Box::default())),
        _ => panic!("no generated Rust for {name}"),
    }
}

/// The generated Rust's answers to `steps`.
pub fn rust_answers(problem: &Problem, steps: &[Step]) -> Vec<Answer> {
    let mut model = rust_model(&problem.name);
    steps
        .iter()
        .filter_map(|s| model.answer(problem, s))
        .collect()
}
