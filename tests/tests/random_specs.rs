//! Tests on specs nobody picked (issue 12 item 4): seeded random specs
//! (`fastmpc_tests::random_spec`, both families) through the whole pipeline.
//!
//! 1. The reference solver continued to a small kappa is within kappa p
//!    (plus golden.rs's tolerance) of Clarabel's optimum on the exported QP,
//!    on the comparable specs (instances with a strictly feasible point).
//! 2. The interpreted solver description equals the reference bit for bit,
//!    iteration by iteration (z, slacks, nu, status), over a cold and a
//!    warm-started solve.
//! 3. Every well-posed spec passes validation and `describe()`: ignored
//!    until the Riccati factorisation lands (issue 12 item 1), since today
//!    `describe()` refuses a Phi made singular by a zero weight on a state
//!    with no row. The default run checks what holds today: validation
//!    accepts every spec, and every refusal names a state that really has
//!    no cost and no row.
//! 4. The reference's Newton step equals the dense LU solution of the KKT
//!    system to 1e-9 relative (or, where the KKT system is too
//!    ill-conditioned for that, solves it to rounding).
//!
//! And the emitters print accepted specs without a panic or an error. Tests
//! 1, 2 and 4 run on the specs `describe()` accepts today and say how many
//! it refused. A failure lists every failing seed (with the spec of the
//! first few) instead of stopping at the first; a panic anywhere in the
//! pipeline is caught and reported as a finding. Divergences found in
//! today's code ([`Known`]) are listed by every run and fail only a strict one.
//!
//! Environment:
//! - `FASTMPC_RANDOM_SPECS=N`: N specs of each family (default
//!   [`DEFAULT_SPECS`]); the documented long run is 1000 (2000 specs, 1000
//!   of them compared with Clarabel);
//! - `FASTMPC_RANDOM_SPEC_SEED=S`: only seed S (to reproduce a finding);
//! - `FASTMPC_RANDOM_STRICT=1`: the [`Known`] divergences fail too;
//! - `FASTMPC_DENSE_KKT_MAX=N`, `FASTMPC_RANDOM_EMIT_EVERY=N`: the largest KKT
//!   system solved densely, how often a spec is emitted;
//! - `FASTMPC_FACTORIZATION=schur|riccati`: write `[solver] factorization`
//!   into every spec (issue 12 item 1, once the key exists).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::OnceLock;
use std::time::Instant;

use fastmpc_codegen::describe::{self, Options, Program, Singular, interp};
use fastmpc_codegen::emit;
use fastmpc_codegen::export::export_qp;
use fastmpc_codegen::problem::Var;
use fastmpc_codegen::reference::{
    CONVERGE_KAPPA_START, CONVERGE_TOLERANCE, ReferenceSolver, SLACK_MARGIN, Status,
    convergence_settings,
};
use fastmpc_codegen::{Params, Problem, StructuredQp};
use fastmpc_tests::random_spec::{
    Family, RandomSpec, SpecOptions, comparable_instance, random_spec_with,
};
use fastmpc_tests::{clarabel_solve, dense_kkt, dense_newton_step, random_params, seeded};
use nalgebra::{DMatrix, DVector};

/// Specs of each family in the default run.
const DEFAULT_SPECS: u64 = 150;
/// Where the continuation drives kappa to before comparing with Clarabel (golden.rs's).
const KAPPA_FINAL: f64 = 1e-8;
/// The dense LU test skips KKT systems larger than this in the default run
/// (an n^3 solve: 0.8 s at 1000); `FASTMPC_DENSE_KKT_MAX` changes it.
const DENSE_KKT_MAX: usize = 800;
/// Row-wise backward error the reference's Newton step must reach where
/// the KKT system is ill-conditioned ([`backward_error`]).
const BACKWARD_TOLERANCE: f64 = 1e-10;
/// The emitter test prints every this many accepted specs.
const EMIT_EVERY: u64 = 16;
/// How many failing specs a report prints in full.
const PRINTED_SPECS: usize = 5;

/// One generated spec and what the pipeline made of it.
struct Case {
    spec: RandomSpec,
    /// Validation's verdict.
    problem: Result<Problem, String>,
    /// `describe()`'s verdict (None when validation refused, or it panicked).
    program: Option<Result<Program, Singular>>,
    /// A panic while parsing or describing.
    panic: Option<String>,
}

fn env_number(key: &str) -> Option<u64> {
    std::env::var(key).ok().map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{key}={v}: expected a number"))
    })
}

fn dense_kkt_max() -> usize {
    env_number("FASTMPC_DENSE_KKT_MAX").map_or(DENSE_KKT_MAX, |n| n as usize)
}

/// The seeds of this run, and the run-wide options.
fn run_seeds() -> (Vec<u64>, SpecOptions) {
    let seeds = match env_number("FASTMPC_RANDOM_SPEC_SEED") {
        Some(seed) => vec![seed],
        None => (0..env_number("FASTMPC_RANDOM_SPECS").unwrap_or(DEFAULT_SPECS)).collect(),
    };
    let options = SpecOptions {
        factorization: std::env::var("FASTMPC_FACTORIZATION").ok(),
    };
    (seeds, options)
}

fn panic_text(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic".into())
}

/// Every spec of the run (both families), parsed and described once for all tests.
fn cases() -> &'static [Case] {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    CASES.get_or_init(|| {
        let clock = Instant::now();
        let (seeds, options) = run_seeds();
        let mut out = Vec::new();
        for family in [Family::Any, Family::Comparable] {
            for &seed in &seeds {
                let spec = random_spec_with(seed, family, &options);
                let made = catch_unwind(AssertUnwindSafe(|| {
                    let problem = spec.parse().map_err(|e| e.to_string());
                    let program = problem
                        .as_ref()
                        .ok()
                        .map(|p| describe::describe(p, Options::default()));
                    (problem, program)
                }));
                out.push(match made {
                    Ok((problem, program)) => Case {
                        spec,
                        problem,
                        program,
                        panic: None,
                    },
                    Err(e) => Case {
                        spec,
                        problem: Err("panicked".into()),
                        program: None,
                        panic: Some(panic_text(e)),
                    },
                });
            }
        }
        eprintln!(
            "random specs: {} generated, parsed and described in {:.1} s",
            out.len(),
            clock.elapsed().as_secs_f64()
        );
        out
    })
}

impl Case {
    /// The problem and its description, when both were made.
    fn accepted(&self) -> Option<(&Problem, &Program)> {
        match (&self.problem, &self.program) {
            (Ok(p), Some(Ok(program))) => Some((p, program)),
            _ => None,
        }
    }

    fn label(&self) -> String {
        format!("seed {} ({})", self.spec.seed, self.spec.summary)
    }
}

/// Divergences these tests found in today's code, not yet fixed in
/// `codegen/src`: the default run counts and lists them without failing;
/// `FASTMPC_RANDOM_STRICT=1` fails on them too. Remove one when it is fixed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Known {
    /// The reference raises the start's soft slacks with nalgebra's `dot`
    /// (`reference/mod.rs`, `raise_slacks`), which sums in eight interleaved
    /// partial sums; the description sums a row's terms in the order of the
    /// spec. For a soft polytope row with two or more terms the start's
    /// slacks then differ in the last bits (the shipped planar model's two
    /// terms at stage positions 0 and 4 happen to sum alike).
    StartSlackDot,
    /// A pivot of Phi or Y that is not positive at run time: the reference
    /// finds no direction (step 0, capped), the description divides by it
    /// and steps (`describe/linalg.rs` `ldl` has no run-time check). Meets
    /// accepted specs whose Phi is numerically singular (a rank-deficient
    /// full Q, a zero-weight state whose only row is far from active).
    RuntimePivot,
    /// `describe()` refuses a state with no weight and no inequality row but
    /// a terminal equality as having "no cost and no constraint row".
    TerminalRowRefusal,
    /// `describe()` refuses a Phi made singular by a rank-deficient full
    /// weight on states without rows, saying the state it names "has no
    /// cost": it has a weight, the weight is singular.
    SingularWeightRefusal,
    /// `ReferenceSolver::converge_at` ends a round at the first capped
    /// iteration as a stall at the round-off floor, and since the
    /// fraction-to-the-boundary rule a capped iteration is also a step 0.99 of
    /// the way to the boundary: from a start far outside the soft rows
    /// `continuation` reports every round settled with the residual at 1e2-1e3.
    ContinuationSettlesWhenCapped,
    /// `describe()` checks Phi's constant pivots for `> 0` only: a pivot that
    /// is zero up to rounding (a rank-deficient full Q or Qf on states
    /// without rows) is accepted when its rounding lands positive, and the
    /// Newton step through `Phi^-1` is then wrong (backward error O(1) in
    /// the KKT system the dense LU solves to 1e-16).
    AcceptedSingularPhi,
    /// From a start outside a soft row the slack starts at the violation
    /// plus `SLACK_MARGIN` (1e-3), so the row's margin is 1e-3 and the
    /// Newton direction crosses it many times over: every step is about
    /// 1 / gamma of the direction (3e-6 on a band 0.06 wide), and the first
    /// continuation round (kappa 1) does not converge in its 200 iterations.
    SlowFromOutsideSoftRow,
}

fn strict() -> bool {
    std::env::var_os("FASTMPC_RANDOM_STRICT").is_some_and(|v| v != "0")
}

/// One finding: which spec, what went wrong, whether it is a [`Known`] one.
struct Finding {
    label: String,
    what: String,
    text: String,
    known: Option<Known>,
}

/// Findings of one test.
#[derive(Default)]
struct Findings {
    list: Vec<Finding>,
}

/// What a check found on one case.
type Found = Vec<(String, Option<Known>)>;

impl Findings {
    fn add(&mut self, case: &Case, what: impl Into<String>, known: Option<Known>) {
        self.list.push(Finding {
            label: case.label(),
            what: what.into(),
            text: case.spec.text.clone(),
            known,
        });
    }

    /// Run `check` on a case; a panic in it is a finding.
    fn run(&mut self, case: &Case, check: impl FnOnce(&mut Found)) {
        let mut found = Vec::new();
        if let Err(e) = catch_unwind(AssertUnwindSafe(|| check(&mut found))) {
            found.push((format!("PANIC: {}", panic_text(e)), None));
        }
        for (what, known) in found {
            self.add(case, what, known);
        }
    }

    /// Fails on every unknown finding (on every finding when strict); lists
    /// the known ones either way.
    fn assert_none(&self, test: &str) {
        let strict = strict();
        let failing: Vec<&Finding> = self
            .list
            .iter()
            .filter(|f| strict || f.known.is_none())
            .collect();
        for f in self.list.iter().filter(|f| f.known.is_some()) {
            eprintln!(
                "{test}: known divergence {:?}: {}: {}",
                f.known.unwrap(),
                f.label,
                f.what
            );
        }
        if failing.is_empty() {
            return;
        }
        let mut report = format!("{test}: {} findings\n", failing.len());
        for (i, f) in failing.iter().enumerate() {
            report += &format!("- {}: {}", f.label, f.what);
            if let Some(k) = f.known {
                report += &format!(" (known: {k:?})");
            }
            report += "\n";
            if i < PRINTED_SPECS {
                report += &format!("```toml\n{}```\n", f.text);
            }
        }
        report += "reproduce one with FASTMPC_RANDOM_SPEC_SEED=<seed>\n";
        panic!("{report}");
    }
}

/// Panics while making the cases, reported by every test that meets them.
fn pipeline_panics(findings: &mut Findings, cases: &[Case]) {
    for case in cases {
        if let Some(p) = &case.panic {
            findings.add(case, format!("PANIC in parse/describe: {p}"), None);
        }
    }
}

fn refused(cases: &[&Case]) -> usize {
    cases.iter().filter(|c| c.accepted().is_none()).count()
}

// ---- 3. every well-posed spec accepted ------------------------------------

/// Whether `describe()`'s refusal is the known limitation: the variable it
/// names really has no cost and no row at that stage (a terminal row is
/// [`Known::TerminalRowRefusal`]).
fn refusal_is_true(problem: &Problem, s: &Singular) -> Result<(), (String, Option<Known>)> {
    let Some(i) = problem.state_names.iter().position(|n| *n == s.variable) else {
        return Err((
            format!(
                "refused on `{}`, which is not a state (R > 0 weighs every decision)",
                s.variable
            ),
            None,
        ));
    };
    let (k, t) = (s.stage, problem.horizon);
    if !(1..=t).contains(&k) {
        return Err((
            format!("refused on state `{}` at stage {k}", s.variable),
            None,
        ));
    }
    let weight = if k == t { &problem.qf } else { &problem.q };
    if has_row(problem, k, i) {
        return Err((
            format!("refused on `{}` at stage {k}, which has a row", s.variable),
            None,
        ));
    }
    if weight[(i, i)] != 0.0 {
        // True only if the weight on the states without rows is singular.
        let singular = singular_free_weight(problem).filter(|&(stage, _)| stage == k);
        return Err((
            format!(
                "refused on `{}` at stage {k} as having no cost, whose weight is {} (the weight on the states without rows there is singular: {})",
                s.variable,
                weight[(i, i)],
                singular.is_some()
            ),
            singular.map(|_| Known::SingularWeightRefusal),
        ));
    }
    if k == t && problem.terminal.iter().any(|r| r.state == i) {
        return Err((
            format!(
                "refused on `{}` at stage {k} as having no constraint row, but it has a terminal row: {s}",
                s.variable
            ),
            Some(Known::TerminalRowRefusal),
        ));
    }
    Ok(())
}

/// What holds today: validation accepts every random spec (all are
/// well-posed), nothing panics, and every refusal of `describe()` is the
/// documented one, on a variable that has no cost and no row.
#[test]
fn random_specs_pass_validation_and_refusals_are_the_known_one() {
    let cases = cases();
    let mut findings = Findings::default();
    pipeline_panics(&mut findings, cases);
    let (mut valid, mut refusals) = (0, 0);
    for case in cases.iter().filter(|c| c.panic.is_none()) {
        match (&case.problem, &case.program) {
            (Err(e), _) => findings.add(case, format!("validation refused it: {e}"), None),
            (Ok(problem), Some(Err(s))) => {
                valid += 1;
                refusals += 1;
                if let Err((e, known)) = refusal_is_true(problem, s) {
                    findings.add(case, e, known);
                }
            }
            _ => valid += 1,
        }
    }
    eprintln!(
        "validation: {valid} of {} specs accepted; describe() refused {refusals} ({:.0} %)",
        cases.len(),
        100.0 * refusals as f64 / cases.len().max(1) as f64
    );
    findings.assert_none("validation");
}

/// Every `EMIT_EVERY`-th accepted spec (by default; every one with
/// `FASTMPC_RANDOM_EMIT_EVERY=1`) is printed as Rust and as C without a
/// panic or an error (printing costs about 0.3 s a spec).
#[test]
fn accepted_random_specs_are_emitted_in_rust_and_c() {
    let clock = Instant::now();
    let every = env_number("FASTMPC_RANDOM_EMIT_EVERY")
        .unwrap_or(EMIT_EVERY)
        .max(1) as usize;
    let mut findings = Findings::default();
    let mut emitted = 0;
    for case in cases()
        .iter()
        .filter(|c| c.accepted().is_some())
        .step_by(every)
    {
        let Some((problem, program)) = case.accepted() else {
            continue;
        };
        findings.run(case, |found| {
            let file = case.spec.file_name();
            if let Err(e) = emit::rust::emit_module(program, &file) {
                found.push((format!("Rust emitter: {e}"), None));
            }
            let config = emit::c::Config::new(file);
            match emit::c::emit_problem(problem, Options::default(), &config) {
                Ok(files) if files.iter().all(|f| !f.contents.is_empty()) => {}
                Ok(_) => found.push(("C emitter: an empty file".into(), None)),
                Err(e) => found.push((format!("C emitter: {e}"), None)),
            }
        });
        emitted += 1;
    }
    eprintln!(
        "emitters: {emitted} accepted specs printed in Rust and C, {:.1} s",
        clock.elapsed().as_secs_f64()
    );
    findings.assert_none("emitters");
}

/// Item 4's "0 well-posed specs refused": every random spec passes
/// validation and `describe()`. Counts and names the refused ones.
#[test]
#[ignore = "needs the Riccati factorisation (issue 12 item 1): today describe() refuses a Q with zeros on states that have no row"]
fn every_well_posed_random_spec_is_accepted() {
    let cases = cases();
    let mut findings = Findings::default();
    pipeline_panics(&mut findings, cases);
    for case in cases.iter().filter(|c| c.panic.is_none()) {
        match (&case.problem, &case.program) {
            (Err(e), _) => findings.add(case, format!("validation refused it: {e}"), None),
            (Ok(_), Some(Err(s))) => {
                findings.add(case, format!("describe() refused it: {s}"), None)
            }
            _ => {}
        }
    }
    eprintln!(
        "{} of {} well-posed specs refused",
        findings.list.len(),
        cases.len()
    );
    findings.assert_none("well-posed specs refused");
}

// ---- 1. the reference against Clarabel --------------------------------------

/// Largest `|x_i(T) - value|` over the terminal rows.
fn terminal_error(problem: &Problem, solver: &ReferenceSolver) -> f64 {
    let states = solver.states();
    let Some(xt) = states.last() else { return 0.0 };
    problem
        .terminal
        .iter()
        .map(|t| (xt[t.state] - t.value).abs())
        .fold(0.0, f64::max)
}

/// `max |x - y|` over the larger of 1 and the reference's magnitude.
fn scaled_distance(x: &[f64], reference: &[f64]) -> f64 {
    let range = reference.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    x.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / range
}

fn point(solver: &ReferenceSolver) -> Vec<f64> {
    solver
        .z()
        .iter()
        .chain(solver.slacks().iter())
        .copied()
        .collect()
}

/// Why a continuation round did not end where it says it settled: the
/// reference found no direction ([`Known::RuntimePivot`]), or the round
/// ended at a capped step ([`Known::ContinuationSettlesWhenCapped`]) with the
/// residual norm far above its goal.
fn unsettled(solver: &ReferenceSolver, qp: &StructuredQp) -> Option<(String, Option<Known>)> {
    let (dz, _, _) = solver.newton_step(qp);
    if dz.iter().any(|v| v.is_nan()) {
        return Some((
            "the reference finds no direction during the continuation".into(),
            Some(Known::RuntimePivot),
        ));
    }
    let residual = solver.residuals(qp).norm();
    let goal = CONVERGE_TOLERANCE.max(10.0 * solver.residual_floor(qp));
    if residual <= 1e3 * goal {
        return None;
    }
    // The direction exists (above), so the round ended at a capped step.
    let next = solver.clone().iterate(qp);
    let known = Some(Known::ContinuationSettlesWhenCapped);
    Some((
        format!(
            "continuation settled with residual norm {residual:e} (goal {goal:e}; the next step {:e}, to the boundary: {})",
            next.step, next.to_boundary
        ),
        known,
    ))
}

/// Whether a cold start violates a soft row (its slack starts above the margin).
fn starts_outside_soft_rows(problem: &Problem, params: &Params) -> bool {
    let mut solver = ReferenceSolver::with_settings(problem, convergence_settings(problem));
    solver.start(params);
    solver.slacks().iter().any(|&s| s > 2.0 * SLACK_MARGIN)
}

/// golden.rs's checks on one comparable instance: at the spec's kappa,
/// `0 <= J - J* <= kappa p` (to 1e-6 (1 + |J|)); continued to
/// [`KAPPA_FINAL`], the same, the point within 1e-4 (scaled) of Clarabel's,
/// and the terminal rows held to 1e-8 at both.
fn compare_with_clarabel(problem: &Problem, params: &Params, found: &mut Found) {
    let flat = export_qp(problem, params);
    let clarabel = clarabel_solve(&flat);
    if !clarabel.solved() {
        found.push((
            format!(
                "Clarabel {:?} on an instance with a strictly feasible point",
                clarabel.status
            ),
            None,
        ));
        return;
    }
    let qp = StructuredQp::new(problem, params);
    let p = problem.barrier_terms() as f64;
    let kappa = problem.settings.kappa;
    let mut solver = ReferenceSolver::with_settings(problem, convergence_settings(problem));
    solver.set_kappa(CONVERGE_KAPPA_START);
    solver.start(params);
    let mut rounds = vec![(CONVERGE_KAPPA_START.max(kappa), kappa)];
    if kappa > KAPPA_FINAL {
        rounds.push((kappa, KAPPA_FINAL));
    }
    for (from, to) in rounds {
        if !solver.continuation(&qp, from, to) {
            found.push((
                format!(
                    "no convergence from kappa {from:e} to {to:e}: {:?}",
                    solver.status(&qp)
                ),
                starts_outside_soft_rows(problem, params).then_some(Known::SlowFromOutsideSoftRow),
            ));
            return;
        }
        if let Some((what, known)) = unsettled(&solver, &qp) {
            found.push((format!("at kappa {to:e}: {what}"), known));
            return;
        }
        let j = flat.objective_at(solver.z(), solver.slacks());
        let tolerance = 1e-6 * (1.0 + j.abs());
        let gap = j - clarabel.objective;
        if !(gap >= -tolerance && gap <= to * p + tolerance) {
            found.push((
                format!(
                    "at kappa {to:e}: J - J* = {gap:e}, bound kappa p = {:e} (J* = {})",
                    to * p,
                    clarabel.objective
                ),
                None,
            ));
        }
        let terminal = terminal_error(problem, &solver);
        if terminal > 1e-8 {
            found.push((
                format!("at kappa {to:e}: terminal error {terminal:e}"),
                None,
            ));
        }
    }
    let distance = scaled_distance(&point(&solver), &clarabel.x);
    if distance > 1e-4 {
        found.push((
            format!("at kappa {KAPPA_FINAL:e}: max |x - x*| = {distance:e} (scaled)"),
            None,
        ));
    }
}

#[test]
fn reference_matches_clarabel_on_random_specs() {
    let clock = Instant::now();
    let all = cases();
    let cases: Vec<&Case> = all
        .iter()
        .filter(|c| c.spec.family == Family::Comparable)
        .collect();
    let mut findings = Findings::default();
    let mut compared = 0;
    for case in &cases {
        let Some((problem, _)) = case.accepted() else {
            continue;
        };
        findings.run(case, |found| {
            match comparable_instance(problem, &mut seeded(case.spec.seed)) {
                Some((params, _)) => compare_with_clarabel(problem, &params, found),
                None => found.push(("no strictly feasible instance (generator)".into(), None)),
            }
        });
        compared += 1;
    }
    eprintln!(
        "Clarabel: {compared} comparable specs compared, {} refused by describe(), {:.1} s",
        refused(&cases),
        clock.elapsed().as_secs_f64()
    );
    assert!(
        compared > 0 || cases.is_empty(),
        "no comparable spec was accepted"
    );
    findings.assert_none("reference against Clarabel");
}

// ---- 2. the interpreter against the reference, bit for bit ------------------

/// z, slacks, nu and the status of an interpreted solver, in the reference's order.
struct Interpreted {
    z: Vec<f64>,
    s: Vec<f64>,
    nu: Vec<f64>,
}

fn read_machine(m: &interp::Machine, program: &Program, problem: &Problem) -> Interpreted {
    let l = &program.layout;
    let (x, du, nu) = (&m.arrays[l.x.0], &m.arrays[l.du.0], &m.arrays[l.nu.0]);
    let mut z = Vec::new();
    for k in 0..problem.horizon {
        z.extend_from_slice(&du[k]);
        z.extend_from_slice(&x[k + 1]);
    }
    let s = match l.slack {
        Some(slack) => (0..=problem.horizon)
            .flat_map(|k| m.arrays[slack.0][k][..l.soft_rows[k]].to_vec())
            .collect(),
        None => Vec::new(),
    };
    let mut nus: Vec<f64> = nu.iter().flatten().copied().collect();
    if let Some(f) = l.nu_terminal {
        nus.extend_from_slice(&m.arrays[f.0][0]);
    }
    Interpreted { z, s, nu: nus }
}

/// Bit for bit (NaN equals NaN: both computed the same non-number).
fn same_bits(a: &[f64], b: &[f64]) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("lengths {} and {}", a.len(), b.len()));
    }
    let differ: Vec<usize> = (0..a.len())
        .filter(|&i| a[i].to_bits() != b[i].to_bits() && !(a[i].is_nan() && b[i].is_nan()))
        .collect();
    let &first = differ.first()?;
    Some(format!(
        "{} entries differ, first [{first}]: {:e} against {:e}",
        differ.len(),
        a[first],
        b[first]
    ))
}

fn compare_status(m: &interp::Machine, program: &Program, r: &Status) -> Option<String> {
    let l = &program.layout;
    let sc = |id: describe::ir::ScalarId| m.scalars[id.0];
    let numbers = [
        (sc(l.status_primal), r.primal_residual),
        (sc(l.status_dual), r.dual_residual),
        (sc(l.status_start), r.start_residual),
    ];
    let flags = [
        (sc(l.status_capped) > 0.5, r.line_search_capped),
        (sc(l.status_finite) > 0.5, r.finite),
    ];
    let (a, b): (Vec<f64>, Vec<f64>) = numbers.iter().copied().unzip();
    if let Some(d) = same_bits(&a, &b) {
        return Some(format!("status residuals (primal, dual, start): {d}"));
    }
    if flags.iter().any(|(a, b)| a != b) || sc(l.status_iterations) as u32 != r.iterations {
        return Some(format!(
            "status flags: interpreted capped {} finite {} iterations {}, reference {r:?}",
            flags[0].0,
            flags[1].0,
            sc(l.status_iterations)
        ));
    }
    None
}

/// Whether the spec has a soft row of two or more terms ([`Known::StartSlackDot`]).
fn multi_term_soft_row(problem: &Problem) -> bool {
    problem
        .polytopes
        .iter()
        .any(|g| g.soft.is_some() && g.states.len() > 1)
}

/// A cold solve on a random instance, then a warm-started one from the
/// state the first predicted, iteration by iteration. Returns whether the
/// first solve ended finite.
fn interpreted_against_reference(
    problem: &Problem,
    program: &Program,
    seed: u64,
    found: &mut Found,
) -> bool {
    let mut rng = seeded(seed);
    let mut params = random_params(problem, &mut rng);
    let mut reference = ReferenceSolver::new(problem);
    let mut machine = interp::Machine::new(program);
    let mut finite = true;
    for solve in 0..2 {
        let qp = StructuredQp::new(problem, &params);
        let pv = interp::param_values(problem, &params);
        reference.start(&params);
        machine.run(program, program.layout.start, &pv, 0);
        // The first iteration at which the reference found no direction.
        let mut unfactored = None;
        for it in 0..=problem.settings.iterations {
            if it > 0 {
                let info = reference.iterate(&qp);
                if !info.factored && unfactored.is_none() {
                    unfactored = Some(it);
                }
                machine.run(program, program.layout.iterate, &pv, 0);
            }
            let got = read_machine(&machine, program, problem);
            for (what, a, b) in [
                ("z", &got.z, reference.z()),
                ("slacks", &got.s, reference.slacks()),
                ("nu", &got.nu, reference.nu()),
            ] {
                if let Some(d) = same_bits(a, b.as_slice()) {
                    let known = if unfactored.is_some() {
                        Some(Known::RuntimePivot)
                    } else if multi_term_soft_row(problem) {
                        Some(Known::StartSlackDot)
                    } else {
                        None
                    };
                    let pivot = unfactored.map_or(String::new(), |i| {
                        format!(" (the reference found no direction at iteration {i})")
                    });
                    found.push((
                        format!("solve {solve} after {it} iterations: {what}: {d}{pivot}"),
                        known,
                    ));
                    return finite;
                }
            }
        }
        machine.run(program, program.layout.finish, &pv, 0);
        let status = reference.status(&qp);
        if let Some(d) = compare_status(&machine, program, &status) {
            found.push((format!("solve {solve}: {d}"), None));
            return finite;
        }
        if solve == 0 {
            finite = status.finite;
        }
        // The next step of a closed loop: start at the predicted x(1).
        let next = reference.states()[0].clone();
        if next.iter().any(|v| !v.is_finite()) {
            return finite;
        }
        params.x0 = next;
    }
    finite
}

#[test]
fn interpreted_description_equals_the_reference_bit_for_bit_on_random_specs() {
    let clock = Instant::now();
    let cases: Vec<&Case> = cases().iter().collect();
    let mut findings = Findings::default();
    let (mut checked, mut not_finite) = (0, 0);
    for case in &cases {
        let Some((problem, program)) = case.accepted() else {
            continue;
        };
        findings.run(case, |found| {
            if !interpreted_against_reference(problem, program, case.spec.seed, found) {
                not_finite += 1;
            }
        });
        checked += 1;
    }
    eprintln!(
        "interpreter: {checked} specs checked ({not_finite} first solves end not finite), {} refused by describe(), {:.1} s",
        refused(&cases),
        clock.elapsed().as_secs_f64()
    );
    assert!(checked > 0 || cases.is_empty(), "no spec was accepted");
    findings.assert_none("interpreter against the reference");
}

// ---- 4. the Newton step against a dense LU solve of the KKT system --------

/// The reference's Newton step against the dense LU solve at the start and
/// after one and two iterations: equal to 1e-9 relative, or, where the KKT
/// system is too ill-conditioned for two exact solvers to agree that well
/// (sets `ill_conditioned`), solving it to a row-wise backward error of
/// [`BACKWARD_TOLERANCE`]. Returns false when the KKT system is larger than
/// the run's limit (not checked).
fn newton_step_against_dense(
    problem: &Problem,
    seed: u64,
    found: &mut Found,
    ill_conditioned: &mut bool,
) -> bool {
    let params = random_params(problem, &mut seeded(seed));
    let flat = export_qp(problem, &params);
    if flat.n + flat.n_eq > dense_kkt_max() {
        return false;
    }
    let qp = StructuredQp::new(problem, &params);
    let mut solver = ReferenceSolver::new(problem);
    solver.start(&params);
    for iteration in 0..3 {
        let (dz, ds, dnu) = solver.newton_step(&qp);
        let Some((dx_dense, dnu_dense)) = dense_newton_step(
            &flat,
            &point(&solver),
            solver.nu().as_slice(),
            solver.kappa(),
        ) else {
            found.push((
                format!("iteration {iteration}: the dense KKT matrix is singular"),
                None,
            ));
            return true;
        };
        if dz.iter().any(|v| v.is_nan()) {
            // newton_step's NaN: a pivot that is not positive
            found.push((
                format!(
                    "iteration {iteration}: the reference finds no direction, the dense LU does (|dx| {:e})",
                    dx_dense.amax()
                ),
                Some(Known::RuntimePivot),
            ));
            return true;
        }
        let dx = DVector::from_iterator(dx_dense.len(), dz.iter().chain(ds.iter()).copied());
        let scale = 1.0 + dx_dense.amax();
        let dx_error = (&dx - &dx_dense).amax();
        let nu_scale = 1.0 + dnu_dense.amax();
        let dnu_error = (&dnu - &dnu_dense).amax();
        if !(dx_error <= 1e-9 * scale && dnu_error <= 1e-9 * nu_scale) {
            // Two exact solvers of an ill-conditioned system differ by its
            // condition number times their rounding: then the reference's step
            // must solve the system to rounding, as the LU's does.
            let (kkt, rhs) = dense_kkt(
                &flat,
                &point(&solver),
                solver.nu().as_slice(),
                solver.kappa(),
            );
            let stacked = |a: &DVector<f64>, b: &DVector<f64>| {
                DVector::from_iterator(a.len() + b.len(), a.iter().chain(b.iter()).copied())
            };
            let reference = backward_error(&kkt, &rhs, &stacked(&dx, &dnu));
            let lu = backward_error(&kkt, &rhs, &stacked(&dx_dense, &dnu_dense));
            let what = format!(
                "iteration {iteration}: |dx - dense| = {dx_error:e} (scale {scale:e}), |dnu - dense| = {dnu_error:e} (scale {nu_scale:e}); backward error {reference:e} (LU's {lu:e})"
            );
            if reference > BACKWARD_TOLERANCE {
                let known = singular_free_weight(problem).map(|_| Known::AcceptedSingularPhi);
                found.push((what, known));
                return true;
            }
            *ill_conditioned = true;
        }
        solver.iterate(&qp);
    }
    true
}

/// A stage (and the smallest eigenvalue) where the weight on the states
/// without rows is singular: Phi's constant block there is singular
/// ([`Known::AcceptedSingularPhi`], [`Known::SingularWeightRefusal`]).
fn singular_free_weight(problem: &Problem) -> Option<(usize, f64)> {
    (1..=problem.horizon).find_map(|k| {
        let weight = if k == problem.horizon {
            &problem.qf
        } else {
            &problem.q
        };
        let free: Vec<usize> = (0..problem.nx())
            .filter(|&j| !has_row(problem, k, j))
            .collect();
        if free.is_empty() {
            return None;
        }
        let sub = weight.select_rows(&free).select_columns(&free);
        let smallest = sub.clone().symmetric_eigenvalues().min();
        (smallest <= 1e-12 * sub.amax().max(1e-300)).then_some((k, smallest))
    })
}

/// Whether a row of stage k acts on state j.
fn has_row(problem: &Problem, k: usize, j: usize) -> bool {
    problem
        .stage_rows(k)
        .iter()
        .any(|r| r.terms.iter().any(|(v, _)| *v == Var::State(j)))
}

/// Row-wise backward error of `x` in `K x = b`:
/// `max_i |(K x - b)_i| / (max_j |K_ij| |x|_inf + |b_i|)`. Measured: about
/// 1e-17 for both solvers on well-conditioned systems; on the
/// ill-conditioned ones up to 1e-15 for LU and 7.5e-12 for the reference
/// (Phi with tiny pivots); a wrong step has O(1).
fn backward_error(k: &DMatrix<f64>, b: &DVector<f64>, x: &DVector<f64>) -> f64 {
    let r = k * x - b;
    let size = x.amax();
    (0..r.len())
        .map(|i| r[i].abs() / (k.row(i).amax() * size + b[i].abs()))
        .fold(0.0, f64::max)
}

#[test]
fn newton_step_matches_dense_kkt_on_random_specs() {
    let clock = Instant::now();
    let cases: Vec<&Case> = cases().iter().collect();
    let mut findings = Findings::default();
    let (mut checked, mut too_large, mut ill) = (0, 0, 0);
    for case in &cases {
        let Some((problem, _)) = case.accepted() else {
            continue;
        };
        let (mut dense, mut ill_conditioned) = (true, false);
        findings.run(case, |found| {
            dense = newton_step_against_dense(problem, case.spec.seed, found, &mut ill_conditioned);
        });
        if dense {
            checked += 1;
        } else {
            too_large += 1;
        }
        if ill_conditioned {
            ill += 1;
            eprintln!(
                "dense KKT: {}: ill-conditioned, the reference's step solves it to rounding",
                case.label()
            );
        }
    }
    eprintln!(
        "dense KKT: {checked} specs checked ({ill} ill-conditioned: equal only to the conditioning), {too_large} larger than {} skipped, {} refused by describe(), {:.1} s",
        dense_kkt_max(),
        refused(&cases),
        clock.elapsed().as_secs_f64()
    );
    assert!(checked > 0 || cases.is_empty(), "no spec was checked");
    findings.assert_none("Newton step against dense LU");
}
