//! The statement order of the description (`codegen/src/describe/schedule.rs`):
//! every pure operation moved to just before its first use.
//!
//! - The order changes no bit: on every shipped model, in f64 and f32, with
//!   and without fused multiply-adds, and with both factorisations, the
//!   scheduled description answers a seeded session of warm and cold solves
//!   (the interpreter, every workspace value compared) exactly as the
//!   tracer's order does. (`generated_vs_reference` and `random_specs` check
//!   the scheduled code against the independent reference solver too.)
//! - It does what it says: in every statement list, a pure operation stands
//!   among the operations that the next statement that is not a `let`
//!   needs (the test prints the temporaries live at once before and after;
//!   the instructions it saves on the Cortex-M4F are in the `m4f` study).

use std::collections::{HashMap, HashSet};

use fastmpc_codegen::describe::interp::{Float, Machine, param_values};
use fastmpc_codegen::describe::ir::{Atom, Op, Stmt, TempId, walk};
use fastmpc_codegen::describe::prune::{op_atoms, stmt_atoms};
use fastmpc_codegen::describe::{Options, Program, describe_unscheduled, describe_with};
use fastmpc_codegen::{Factorization, Precision};
use fastmpc_tests::c::{Step, session};
use fastmpc_tests::{CROSS_MODELS, load_model};

/// Solves per session.
const INSTANCES: usize = 6;

fn both(name: &str, precision: Precision, fma: bool, f: Factorization) -> Option<[Program; 2]> {
    let problem = load_model(name);
    let options = Options {
        precision: Some(precision),
        fma: Some(fma),
        ..Options::default()
    };
    let scheduled = describe_with(&problem, options, f).ok()?;
    let traced = describe_unscheduled(&problem, options, f).expect("described once already");
    Some([scheduled, traced])
}

/// Every workspace value and scalar after each step of `steps`.
fn states<F: Float>(
    program: &Program,
    problem: &fastmpc_codegen::Problem,
    steps: &[Step],
) -> Vec<Vec<u64>> {
    let l = &program.layout;
    let mut m: Machine<F> = Machine::zeroed(program).expect("a valid description");
    let mut out = Vec::new();
    for step in steps {
        match step {
            Step::Reset => m = Machine::zeroed(program).expect("a valid description"),
            Step::Solve {
                params, iterations, ..
            } => {
                let values = param_values(problem, params);
                m.run(program, l.solve, &values, *iterations as usize);
                let mut bits: Vec<u64> = m.scalars.iter().map(|v| v.to_f64().to_bits()).collect();
                for array in &m.arrays {
                    bits.extend(array.iter().flatten().map(|v| v.to_f64().to_bits()));
                }
                out.push(bits);
            }
            // The target state is computed outside the description.
            Step::Target { .. } => {}
        }
    }
    out
}

#[test]
fn scheduled_description_computes_every_value_as_the_traced_one() {
    let mut compared = 0;
    for name in CROSS_MODELS {
        let problem = load_model(name);
        for precision in [Precision::F64, Precision::F32] {
            for fma in [false, true] {
                for f in [Factorization::Schur, Factorization::Riccati] {
                    let Some([scheduled, traced]) = both(name, precision, fma, f) else {
                        continue;
                    };
                    let steps = session(&problem, 0x5ced ^ name.len() as u64, INSTANCES, false);
                    let (a, b) = match precision {
                        Precision::F64 => (
                            states::<f64>(&scheduled, &problem, &steps),
                            states::<f64>(&traced, &problem, &steps),
                        ),
                        Precision::F32 => (
                            states::<f32>(&scheduled, &problem, &steps),
                            states::<f32>(&traced, &problem, &steps),
                        ),
                    };
                    assert_eq!(a.len(), b.len());
                    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                        if let Some(i) = (0..x.len()).find(|&i| x[i] != y[i]) {
                            panic!(
                                "{name} ({}, fma {fma}, {f:?}): solve {k}: value {i} is {:e} scheduled, {:e} traced",
                                precision.name(),
                                f64::from_bits(x[i]),
                                f64::from_bits(y[i])
                            );
                        }
                    }
                    compared += 1;
                }
            }
        }
    }
    assert!(
        compared >= 4 * CROSS_MODELS.len(),
        "{compared} descriptions compared"
    );
}

/// Whether `op` is pure: the same operands give the same value anywhere.
fn pure(op: &Op) -> bool {
    !matches!(op, Op::Load(_) | Op::LoadScalar(_) | Op::LoadAcc(_))
}

/// The pure operations of `body` (and of its nested lists) that stand
/// before a statement that does not need them: in the scheduled order, the
/// statements between a pure operation and the next statement that is not a
/// `let` are what that statement needs, and nothing else.
fn misplaced(body: &[Stmt], out: &mut Vec<TempId>) {
    let mut needed: HashSet<TempId> = HashSet::new();
    // Backwards: at a statement that is not a `let` (or reads an
    // accumulator), `needed` restarts from what it reads.
    for s in body.iter().rev() {
        match s {
            Stmt::Let(t, op) if !matches!(op, Op::LoadAcc(_)) => {
                if pure(op) && !needed.contains(t) {
                    out.push(*t);
                }
                if needed.contains(t) {
                    needed.extend(op_temps(op));
                }
            }
            _ => {
                needed.clear();
                let mut reads = Vec::new();
                walk(std::slice::from_ref(s), &mut |s| {
                    reads.extend(stmt_atoms(s).into_iter().filter_map(temp));
                });
                needed.extend(reads);
            }
        }
        match s {
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => misplaced(body, out),
            Stmt::If {
                then, otherwise, ..
            } => {
                misplaced(then, out);
                misplaced(otherwise, out);
            }
            _ => {}
        }
    }
}

fn temp(a: Atom) -> Option<TempId> {
    match a {
        Atom::Temp(t) => Some(t),
        Atom::Num(_) => None,
    }
}

fn op_temps(op: &Op) -> Vec<TempId> {
    op_atoms(op).into_iter().filter_map(temp).collect()
}

#[test]
fn every_pure_operation_stands_just_before_what_needs_it() {
    for name in CROSS_MODELS {
        for f in [Factorization::Schur, Factorization::Riccati] {
            let Some([scheduled, traced]) = both(name, Precision::F32, false, f) else {
                continue;
            };
            let iterate = scheduled.layout.iterate;
            let (now, before) = (live(&scheduled, iterate), live(&traced, iterate));
            println!(
                "{name} ({f:?}): temporaries live at once, scheduled: at most {}, {:.1} on average; the tracer's order: {}, {:.1}",
                now.peak, now.mean, before.peak, before.mean
            );
            let mut out = Vec::new();
            for function in &scheduled.functions {
                misplaced(&function.body, &mut out);
            }
            assert!(
                out.is_empty(),
                "{name} ({f:?}): {} pure operations stand before statements that do not need them ({:?} ...)",
                out.len(),
                &out[..out.len().min(5)]
            );
            // The tracer's order has them (else this checks nothing).
            let mut traced_out = Vec::new();
            for function in &traced.functions {
                misplaced(&function.body, &mut traced_out);
            }
            assert!(
                !traced_out.is_empty(),
                "{name} ({f:?}): the tracer's order is already scheduled"
            );
        }
    }
}

/// The most temporaries live at once in `function`'s statements, in the
/// order the emitters print them (from a definition to its last use).
fn live(program: &Program, function: fastmpc_codegen::describe::ir::FunctionId) -> Live {
    let mut position = 0;
    let mut def: HashMap<TempId, usize> = HashMap::new();
    let mut last: HashMap<TempId, usize> = HashMap::new();
    walk(&program.functions[function.0].body, &mut |s| {
        position += 1;
        for a in stmt_atoms(s) {
            if let Atom::Temp(t) = a {
                last.insert(t, position);
            }
        }
        if let Stmt::Let(t, _) = s {
            def.insert(*t, position);
        }
    });
    let mut change = vec![0i64; position + 2];
    for (t, d) in &def {
        let end = last.get(t).copied().unwrap_or(*d).max(*d);
        change[*d] += 1;
        change[end + 1] -= 1;
    }
    let (mut live, mut peak, mut sum) = (0i64, 0i64, 0i64);
    for c in change {
        live += c;
        peak = peak.max(live);
        sum += live;
    }
    Live {
        peak: peak as usize,
        mean: sum as f64 / position.max(1) as f64,
    }
}

/// Temporaries live at once: the most, and the mean over statements.
#[derive(Debug, Clone, Copy)]
struct Live {
    peak: usize,
    mean: f64,
}
