//! Tests on specs nobody picked (issue 12 item 4): seeded random specs
//! (`fastmpc_tests::random_spec`, both families) through the whole pipeline.
//!
//! 1. The reference solver continued to a small kappa is within kappa p
//!    (plus golden.rs's tolerance) of Clarabel's optimum on the exported QP,
//!    on the comparable specs (instances with a strictly feasible point).
//! 2. The interpreted solver description equals the reference bit for bit,
//!    iteration by iteration (z, slacks, nu, status), over a cold and a
//!    warm-started solve: for the factorisation auto picks, and for the
//!    other one too where the Schur complement applies.
//! 3. Every spec (each is well-posed by construction) is accepted by the one
//!    decision every doorway takes (`pipeline::parse`).
//! 4. On a sample of the specs with a run-time model, weights or reference,
//!    the emitted C and the emitted Rust, compiled and run over a seeded
//!    session, answer as the interpreter does, bit for bit.
//!
//! And the emitters print accepted specs without a panic or an error. The
//! dense LU check of the Newton step on random specs, for both
//! factorisations, is in `factorizations.rs`. A failure lists every failing
//! seed (with the spec of the first few) instead of stopping at the first;
//! a panic anywhere in the pipeline is caught and reported as a finding.
//! Divergences found in today's code ([`Known`]) are listed by every run
//! and fail only a strict one.
//!
//! Environment:
//! - `FASTMPC_RANDOM_SPECS=N`: N specs of each family (default
//!   [`DEFAULT_SPECS`] with FASTMPC_FULL_TESTS=1, else [`SHORT_SPECS`]);
//!   the documented long run is 1000 (2000 specs, 1000
//!   of them compared with Clarabel);
//! - `FASTMPC_RANDOM_RUNTIME_SPECS=N`: N specs of each family with a
//!   run-time model, weights or reference (issue 20; default
//!   [`DEFAULT_RUNTIME_SPECS`]); the documented long run is 1000;
//! - `FASTMPC_RANDOM_SPEC_SEED=S`: only seed S (to reproduce a finding);
//! - `FASTMPC_RANDOM_STRICT=1`: the [`Known`] divergences fail too;
//! - `FASTMPC_RANDOM_EMIT_EVERY=N`: how often a spec is emitted.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::OnceLock;
use std::time::Instant;

use fastmpc_codegen::describe::{self, Options, Program, interp};
use fastmpc_codegen::emit;
use fastmpc_codegen::instance::clarabel_qp::solve as solve_clarabel;
use fastmpc_codegen::instance::export::{FlatQp, export_qp};
use fastmpc_codegen::pipeline::{self, Accepted};
use fastmpc_codegen::reference::{
    CONVERGE_KAPPA_START, CONVERGE_TOLERANCE, ReferenceSolver, SLACK_MARGIN, Status,
    convergence_settings,
};
use fastmpc_codegen::spec::problem::{Factorization, Settings};
use fastmpc_codegen::{Params, Problem, StructuredQp};
use fastmpc_tests::random_spec::{
    Family, RandomSpec, SpecOptions, comparable_instance, random_spec_with,
};
use fastmpc_tests::{
    MachinePoint, clarabel_solve, default_clarabel_settings, random_params, reference_point,
    scaled_distance, seeded, terminal_error,
};

/// Extra passes of 200 iterations at the last kappa of a round that ran out.
const EXTRA_PASSES: usize = 4;
/// Specs of each family in the default run (with FASTMPC_FULL_TESTS=1).
const DEFAULT_SPECS: u64 = 150;
/// Issue 20's specs (run-time model, weights, reference) of each family in
/// the default run (with FASTMPC_FULL_TESTS=1).
const DEFAULT_RUNTIME_SPECS: u64 = 100;
/// Specs of each family when the long studies are off.
const SHORT_SPECS: u64 = 40;
/// Issue 20's specs of each family when the long studies are off.
const SHORT_RUNTIME_SPECS: u64 = 25;
/// Where the continuation drives kappa to before comparing with Clarabel (golden.rs's).
const KAPPA_FINAL: f64 = 1e-8;
/// The emitter test prints every this many accepted specs.
const EMIT_EVERY: u64 = 16;
/// The C test compiles every this many accepted run-time specs.
const C_EVERY: u64 = 8;
/// How many failing specs a report prints in full.
const PRINTED_SPECS: usize = 5;

/// One generated spec and what the pipeline made of it.
struct Case {
    spec: RandomSpec,
    /// The one decision every doorway takes (`pipeline::parse`): the
    /// problem with `auto` resolved, and its description.
    accepted: Result<Accepted, String>,
    /// The other factorisation's description where it applies (Riccati
    /// when auto picked Schur; Schur when auto picked Riccati and Phi is
    /// structurally non-singular), with the problem set to it.
    other: Option<(Problem, Program)>,
    /// A panic while parsing or describing.
    panic: Option<String>,
}

fn env_number(key: &str) -> Option<u64> {
    std::env::var(key).ok().map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{key}={v}: expected a number"))
    })
}

/// Whether the long studies run in full (FASTMPC_FULL_TESTS=1; said once).
fn full_run() -> bool {
    static FULL: OnceLock<bool> = OnceLock::new();
    *FULL.get_or_init(|| {
        fastmpc_tests::full_tests(
            "random_specs",
            &format!(
                "{SHORT_SPECS} of {DEFAULT_SPECS} specs per family, \
                 {SHORT_RUNTIME_SPECS} of {DEFAULT_RUNTIME_SPECS} run-time specs"
            ),
        )
    })
}

/// The seeds of this run, and the run-wide options: today's specs, then
/// issue 20's (run-time model, weights and reference) of their own seeds.
/// Without FASTMPC_RANDOM_SPECS (or _RUNTIME_SPECS) the counts are the
/// full run's with FASTMPC_FULL_TESTS=1, else the short run's.
fn run_seeds() -> Vec<(Vec<u64>, SpecOptions)> {
    let only = env_number("FASTMPC_RANDOM_SPEC_SEED");
    let seeds = |key: &str, full: u64, short: u64| match only {
        Some(seed) => vec![seed],
        None => {
            (0..env_number(key).unwrap_or_else(|| if full_run() { full } else { short })).collect()
        }
    };
    vec![
        (
            seeds("FASTMPC_RANDOM_SPECS", DEFAULT_SPECS, SHORT_SPECS),
            SpecOptions::default(),
        ),
        (
            seeds(
                "FASTMPC_RANDOM_RUNTIME_SPECS",
                DEFAULT_RUNTIME_SPECS,
                SHORT_RUNTIME_SPECS,
            ),
            SpecOptions {
                runtime: true,
                ..SpecOptions::default()
            },
        ),
    ]
}

fn panic_text(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic".into())
}

/// One spec through the one decision every doorway takes; a panic is kept.
fn make_case(spec: RandomSpec) -> Case {
    let made = catch_unwind(AssertUnwindSafe(|| {
        let accepted = pipeline::parse(&spec.text, &spec.file_name(), Options::default())
            .map_err(|e| e.to_string());
        let other = accepted.as_ref().ok().and_then(other_factorization);
        (accepted, other)
    }));
    match made {
        Ok((accepted, other)) => Case {
            spec,
            accepted,
            other,
            panic: None,
        },
        Err(e) => Case {
            spec,
            accepted: Err("panicked".into()),
            other: None,
            panic: Some(panic_text(e)),
        },
    }
}

/// Every spec of the run (both families), parsed and described once for all tests.
fn cases() -> &'static [Case] {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    CASES.get_or_init(|| {
        let clock = Instant::now();
        let runs = run_seeds();
        let work: Vec<(Family, u64, &SpecOptions)> = runs
            .iter()
            .flat_map(|(seeds, options)| {
                [Family::Any, Family::Comparable]
                    .into_iter()
                    .flat_map(move |family| seeds.iter().map(move |&seed| (family, seed, options)))
            })
            .collect();
        // Parsing and describing is most of the set-up: spread over the cores.
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let chunk = work.len().div_ceil(threads).max(1);
        let out: Vec<Case> = std::thread::scope(|scope| {
            let handles: Vec<_> = work
                .chunks(chunk)
                .map(|part| {
                    scope.spawn(move || {
                        part.iter()
                            .map(|&(family, seed, options)| {
                                make_case(random_spec_with(seed, family, options))
                            })
                            .collect::<Vec<Case>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().expect("make_case catches panics"))
                .collect()
        });
        eprintln!(
            "random specs: {} generated, parsed and described in {:.1} s",
            out.len(),
            clock.elapsed().as_secs_f64()
        );
        out
    })
}

/// The factorisation auto did not pick, described, where it applies.
fn other_factorization(accepted: &Accepted) -> Option<(Problem, Program)> {
    let other = match accepted.program.factorization {
        Factorization::Schur => Factorization::Riccati,
        _ => Factorization::Schur,
    };
    let program = describe::describe_with(&accepted.problem, Options::default(), other).ok()?;
    let mut problem = accepted.problem.clone();
    problem.settings.factorization = other;
    Some((problem, program))
}

impl Case {
    /// The problem and its description, when the spec was accepted.
    fn accepted(&self) -> Option<(&Problem, &Program)> {
        self.accepted
            .as_ref()
            .ok()
            .map(|a| (&a.problem, &a.program))
    }

    /// Every accepted factorisation: auto's pick, then the other where it applies.
    fn factorizations(&self) -> Vec<(&Problem, &Program)> {
        self.accepted()
            .into_iter()
            .chain(self.other.as_ref().map(|(p, program)| (p, program)))
            .collect()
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
    /// A pivot of the Newton system that is not positive at run time: the
    /// reference finds no direction (step 0, capped) in the continuation
    /// towards a tiny kappa, with Riccati too (a Schur continuation goes on
    /// with Riccati first), so the comparison with Clarabel stops there.
    RuntimePivot,
    /// From a start outside a soft row the slack starts at the violation
    /// plus `SLACK_MARGIN` (1e-3), so the row's margin is 1e-3 and the
    /// Newton direction crosses it many times over: every step is about
    /// 1 / gamma of the direction (3e-6 on a band 0.06 wide), and the first
    /// continuation round (kappa 1) does not converge in its 200 iterations
    /// nor in [`EXTRA_PASSES`] more.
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

/// Item 4's "0 well-posed specs refused": every random spec is well-posed
/// by construction (R > 0, Q, Qf >= 0, independent and reachable terminal
/// rows, hard rows with an interior: `fastmpc_tests::random_spec`), so the
/// one decision every doorway takes (`pipeline::parse`) accepts each, and
/// nothing panics. Counts the factorisations auto picks.
#[test]
fn every_well_posed_random_spec_is_accepted() {
    let cases = cases();
    let mut findings = Findings::default();
    pipeline_panics(&mut findings, cases);
    let (mut schur, mut riccati, mut schur_applies) = (0, 0, 0);
    for case in cases.iter().filter(|c| c.panic.is_none()) {
        match &case.accepted {
            Err(e) => findings.add(case, format!("refused: {e}"), None),
            Ok(a) => {
                match a.program.factorization {
                    Factorization::Schur => schur += 1,
                    _ => riccati += 1,
                }
                if a.program.factorization == Factorization::Schur || case.other.is_some() {
                    schur_applies += 1;
                }
            }
        }
    }
    eprintln!(
        "acceptance: {} of {} well-posed specs refused; auto picked Schur on {schur}, Riccati on {riccati}; Schur applies to {schur_applies}",
        findings.list.len(),
        cases.len()
    );
    findings.assert_none("well-posed specs refused");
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
        let Ok(accepted) = &case.accepted else {
            continue;
        };
        findings.run(case, |found| {
            let file = case.spec.file_name();
            if let Err(e) = accepted.rust_module(&file) {
                found.push((format!("Rust emitter: {e}"), None));
            }
            match accepted.c_folder(&emit::c::Config::new(file)) {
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

// ---- 1. the reference against Clarabel --------------------------------------

/// Why a continuation round did not end where it says it settled: the
/// reference found no direction ([`Known::RuntimePivot`]), or the round
/// stalled with the residual norm far above its goal.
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
    let next = solver.clone().iterate(qp);
    Some((
        format!(
            "continuation settled with residual norm {residual:e} (goal {goal:e}; the next step {:e}, to the boundary: {})",
            next.step, next.to_boundary
        ),
        None,
    ))
}

/// What the comparisons with Clarabel measured.
#[derive(Default)]
struct ClarabelStats {
    /// The largest `|J - J*| / (kappa p + tolerance)` (the error relative to
    /// the bound; at most 1 when the check holds).
    worst: f64,
    /// Continuations that went on with Riccati where Schur lost its pivots.
    riccati_at_small_kappa: usize,
    /// Instances Clarabel solved only at its default tolerances.
    clarabel_defaults: usize,
    /// Points more than 1e-4 apart (scaled) along directions where the
    /// cost is flat to within the bound, and the largest such distance.
    apart_where_flat: usize,
    largest_flat_distance: f64,
}

/// `ReferenceSolver::continuation` from `from` to `to`, and when a round
/// ran out of iterations (from a start far outside a soft row 200 are not
/// always enough) up to [`EXTRA_PASSES`] more at `to`. Whether it settled.
fn continue_to(solver: &mut ReferenceSolver, qp: &StructuredQp, from: f64, to: f64) -> bool {
    solver.continuation(qp, from, to) || (0..EXTRA_PASSES).any(|_| solver.continuation(qp, to, to))
}

/// Whether a cold start violates a soft row (its slack starts above the margin).
fn starts_outside_soft_rows(problem: &Problem, params: &Params) -> bool {
    let mut solver = ReferenceSolver::with_settings(problem, convergence_settings(problem));
    solver.start(params);
    solver.slacks().iter().any(|&s| s > 2.0 * SLACK_MARGIN)
}

/// golden.rs's checks on one comparable instance: at the spec's kappa,
/// `0 <= J - J* <= kappa p` (to 1e-6 (1 + |J|)); continued to
/// [`KAPPA_FINAL`], the same, the point within 1e-4 (scaled) of Clarabel's
/// or apart only where the cost is flat, and the terminal rows held to
/// 1e-8 at both.
fn compare_with_clarabel(
    problem: &Problem,
    params: &Params,
    found: &mut Found,
    stats: &mut ClarabelStats,
) {
    let flat = export_qp(problem, params);
    let mut clarabel = clarabel_solve(&flat);
    if !clarabel.solved() {
        // Clarabel's tolerances of 1e-10 are beyond its reach on a few
        // long, weakly weighted instances (InsufficientProgress): its own
        // defaults (1e-8) then, which the objective's tolerance still covers.
        let tight = clarabel.status;
        clarabel = solve_clarabel(&flat, default_clarabel_settings())
            .expect("the flat QP has consistent dimensions");
        if !clarabel.solved() {
            found.push((
                format!(
                    "Clarabel {tight:?} at 1e-10, {:?} at its defaults, on an instance with a strictly feasible point",
                    clarabel.status
                ),
                None,
            ));
            return;
        }
        stats.clarabel_defaults += 1;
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
        let mut settled = continue_to(&mut solver, &qp, from, to);
        if !settled
            && solver.settings().factorization == Factorization::Schur
            && !solver.status(&qp).factored
        {
            // Schur's pivots lost their sign on the way down (barrier
            // curvatures far above the weights): go on with the Riccati
            // recursion from the same point, as below.
            let settings = Settings {
                factorization: Factorization::Riccati,
                ..*solver.settings()
            };
            solver.set_settings(settings);
            stats.riccati_at_small_kappa += 1;
            settled = continue_to(&mut solver, &qp, from, to);
        }
        if !settled {
            found.push((
                format!(
                    "no convergence from kappa {from:e} to {to:e}: {:?}",
                    solver.status(&qp)
                ),
                starts_outside_soft_rows(problem, params).then_some(Known::SlowFromOutsideSoftRow),
            ));
            return;
        }
        let mut why = unsettled(&solver, &qp);
        if matches!(why, Some((_, Some(Known::RuntimePivot))))
            && solver.settings().factorization == Factorization::Schur
        {
            // Schur's pivots lose their sign first at a tiny kappa (barrier
            // curvatures 1e8 times the weights and more): the comparison
            // goes on with the Riccati recursion from the same point.
            let settings = Settings {
                factorization: Factorization::Riccati,
                ..*solver.settings()
            };
            solver.set_settings(settings);
            stats.riccati_at_small_kappa += 1;
            continue_to(&mut solver, &qp, to, to);
            why = unsettled(&solver, &qp);
        }
        if let Some((what, known)) = why {
            found.push((format!("at kappa {to:e}: {what}"), known));
            return;
        }
        let j = flat.objective_at(solver.z(), solver.slacks());
        let tolerance = 1e-6 * (1.0 + j.abs());
        let gap = j - clarabel.objective;
        stats.worst = stats.worst.max(gap.abs() / (to * p + tolerance));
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
    // The point: within 1e-4 (scaled) of Clarabel's; or else apart only
    // where the cost is flat to within the objective's bound. By the
    // optimality of x*, every feasible x has J(x) - J* >= (x - x*)'P(x - x*)/2,
    // so the barrier's suboptimality kappa p allows the points to differ by
    // up to sqrt(2 kappa p / lambda) along a direction of curvature lambda
    // (an unweighted last state behind a small input weight: 1e-3 apart at
    // kappa 1e-8, closing as sqrt(kappa) further on). A point apart in a
    // direction that costs more than that is a wrong point.
    let point = reference_point(&solver);
    let distance = scaled_distance(&point, &clarabel.x);
    let curved = half_p_distance(&flat, &point, &clarabel.x);
    let j = flat.objective(&point);
    let flat_apart = curved <= KAPPA_FINAL * p + 1e-6 * (1.0 + j.abs());
    if distance > 1e-4 && flat_apart {
        stats.apart_where_flat += 1;
        stats.largest_flat_distance = stats.largest_flat_distance.max(distance);
    }
    if distance > 1e-4 && !flat_apart {
        let (worst, _) = point
            .iter()
            .zip(&clarabel.x)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0, 0.0), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        found.push((
            format!(
                "at kappa {KAPPA_FINAL:e}: max |x - x*| = {distance:e} (scaled) at {}; (x - x*)'P(x - x*)/2 = {:e}, J - J* = {:e}, kappa p = {:e}",
                flat.variables[worst],
                half_p_distance(&flat, &point, &clarabel.x),
                flat.objective(&point) - clarabel.objective,
                KAPPA_FINAL * problem.barrier_terms() as f64,
            ),
            None,
        ));
    }
}

/// `(x - y)' P (x - y) / 2` on the flat QP: by the optimality of y, at most
/// `J(x) - J(y)` for every feasible x.
fn half_p_distance(flat: &FlatQp, x: &[f64], y: &[f64]) -> f64 {
    let d: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    flat.objective(&d) - flat.q.iter().zip(&d).map(|(q, d)| q * d).sum::<f64>()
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
    let (mut compared, mut stats) = (0, ClarabelStats::default());
    for case in &cases {
        let Some((problem, _)) = case.accepted() else {
            continue;
        };
        findings.run(case, |found| {
            match comparable_instance(problem, &mut seeded(case.spec.seed)) {
                Some((params, _)) => compare_with_clarabel(problem, &params, found, &mut stats),
                None => found.push(("no strictly feasible instance (generator)".into(), None)),
            }
        });
        compared += 1;
    }
    eprintln!(
        "Clarabel: {compared} comparable specs compared ({} refused; {} went on with Riccati where Schur lost its pivots at a small kappa; {} solved by Clarabel at its default tolerances only); largest |J - J*| / (kappa p + 1e-6 (1 + |J|)) = {:.3}; {} points more than 1e-4 apart where the cost is flat (largest {:.1e}), {:.1} s",
        refused(&cases),
        stats.riccati_at_small_kappa,
        stats.clarabel_defaults,
        stats.worst,
        stats.apart_where_flat,
        stats.largest_flat_distance,
        clock.elapsed().as_secs_f64()
    );
    assert!(
        compared > 0 || cases.is_empty(),
        "no comparable spec was accepted"
    );
    findings.assert_none("reference against Clarabel");
}

// ---- 2. the interpreter against the reference, bit for bit ------------------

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
    let mut machine = interp::Machine::new(program).expect("a valid description");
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
            let got = MachinePoint::read(&machine, program, problem);
            for (what, a, b) in [
                ("z", &got.z, reference.z()),
                ("slacks", &got.s, reference.slacks()),
                ("nu", &got.nu, reference.nu()),
            ] {
                if let Some(d) = same_bits(a, b.as_slice()) {
                    let known = unfactored.map(|_| Known::RuntimePivot);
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
        // `finish`, as the generated one: a code that forgets the warm
        // start (Stalled, NotFinite, HardRowBroken) makes the next start cold.
        let status = reference.finish(&qp);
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
    let (mut checked, mut both, mut not_finite) = (0, 0, 0);
    for case in &cases {
        let factorizations = case.factorizations();
        for &(problem, program) in &factorizations {
            findings.run(case, |found| {
                let start = found.len();
                if !interpreted_against_reference(problem, program, case.spec.seed, found) {
                    not_finite += 1;
                }
                let f = program.factorization.name();
                for (what, _) in &mut found[start..] {
                    *what = format!("{f}: {what}");
                }
            });
        }
        checked += usize::from(!factorizations.is_empty());
        both += usize::from(factorizations.len() == 2);
    }
    eprintln!(
        "interpreter: {checked} specs checked ({both} with both factorisations; {not_finite} first solves end not finite), {} refused, {:.1} s",
        refused(&cases),
        clock.elapsed().as_secs_f64()
    );
    assert!(checked > 0 || cases.is_empty(), "no spec was accepted");
    findings.assert_none("interpreter against the reference");
}

// ---- 4. issue 20: the emitted C and Rust against the interpreter -----------

/// One run-time spec's C and Rust, emitted into `dir`, compiled and run
/// over a seeded session, against the interpreter's answers.
fn emitted_against_interpreter(case: &Case, dir: &std::path::Path, found: &mut Found) {
    use fastmpc_tests::c::{
        bit_difference, compile_harness, interpreted_answers_of, parse_answers, run, session,
        stdin_text,
    };
    use fastmpc_tests::rust_harness::compile_rust_harness;
    let Ok(accepted) = &case.accepted else {
        return;
    };
    let name = accepted.problem.name.clone();
    // Both families draw the same seeds: one folder per family and seed.
    let folder = dir.join(format!("{name}-{:?}", case.spec.family));
    if let Err(e) = accepted.write_c_folder(&emit::c::Config::new(case.spec.file_name()), &folder) {
        found.push((format!("C emitter: {e}"), None));
        return;
    }
    let binary = folder.join("harness");
    if let Err(e) = compile_harness("cc", &folder, &name, &["-O1"], &binary) {
        found.push((format!("C compiler: {e}"), None));
        return;
    }
    let rust_binary =
        match compile_rust_harness(accepted, &case.spec.file_name(), &folder.join("rust")) {
            Ok(binary) => binary,
            Err(e) => {
                found.push((e, None));
                return;
            }
        };
    let steps = session(&accepted.problem, case.spec.seed, 12, false);
    let input = stdin_text(&accepted.problem, &steps);
    let interpreted = interpreted_answers_of::<f64>(&accepted.program, &accepted.problem, &steps);
    for (language, binary) in [("C", &binary), ("Rust", &rust_binary)] {
        let answers = match run(binary, None, &input) {
            Ok(out) => parse_answers(&out),
            Err(e) => {
                found.push((format!("{language} harness: {e}"), None));
                continue;
            }
        };
        if let Some(d) = bit_difference(&answers, &interpreted) {
            found.push((format!("{language} against the interpreter: {d}"), None));
        }
    }
}

/// Every `FASTMPC_RANDOM_C_EVERY`-th accepted spec with a run-time model,
/// weights or reference (default [`C_EVERY`]) is emitted in C and in Rust,
/// compiled with the test harnesses (the C with strict warnings, the Rust
/// with rustc `-D warnings`, both speaking `tests/c/harness.c`'s protocol)
/// and run over one seeded session of random run-time values (cold and
/// warm solves, resets, 0 and a few iterations, step by step): the C's
/// answers, the Rust's and the interpreter's are equal bit for bit.
#[test]
fn emitted_c_and_rust_equal_the_interpreter_on_random_runtime_specs() {
    use fastmpc_tests::c::{require, scratch};
    if !require("cc", "the C compiler the harness is built with")
        || !require("rustc", "the Rust compiler the harness is built with")
    {
        return;
    }
    let clock = Instant::now();
    let every = env_number("FASTMPC_RANDOM_C_EVERY")
        .unwrap_or(C_EVERY)
        .max(1) as usize;
    let dir = scratch(env!("CARGO_TARGET_TMPDIR"), "random-runtime");
    let runtime_cases: Vec<&Case> = cases()
        .iter()
        .filter(|c| c.accepted().is_some_and(|(p, _)| p.runtime.any()))
        .step_by(every)
        .collect();
    // Compiling is most of it: spread over the cores.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = runtime_cases.len().div_ceil(threads).max(1);
    let parts: Vec<Findings> = std::thread::scope(|scope| {
        let handles: Vec<_> = runtime_cases
            .chunks(chunk)
            .map(|part| {
                let dir = &dir;
                scope.spawn(move || {
                    let mut findings = Findings::default();
                    for case in part {
                        findings.run(case, |found| emitted_against_interpreter(case, dir, found));
                    }
                    findings
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("Findings::run catches panics"))
            .collect()
    });
    let compared = runtime_cases.len();
    let findings = Findings {
        list: parts.into_iter().flat_map(|f| f.list).collect(),
    };
    eprintln!(
        "C and Rust: {compared} run-time specs emitted, compiled and compared with the interpreter, {:.1} s",
        clock.elapsed().as_secs_f64()
    );
    findings.assert_none("emitted C and Rust against the interpreter");
}
