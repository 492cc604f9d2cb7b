//! A solver description that breaks a rule the consumers rely on is refused
//! by every consumer: the interpreter, the Rust emitter and the C emitter
//! (`Program::validate`, describe/validate.rs).

use fastmpc_codegen::describe::interp::{Machine, param_values};
use fastmpc_codegen::describe::ir::*;
use fastmpc_codegen::emit::{c, rust};
use fastmpc_codegen::instance::params_file::default_params;
use fastmpc_codegen::pipeline::{self, Accepted};

fn axis() -> Accepted {
    let path = format!(
        "{}/../generated/models/ardrone_axis.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    pipeline::load(path, Default::default()).expect("the shipped axis spec")
}

/// The first stage loop of `body` (depth first), for a mutation.
fn first_stage_loop(body: &mut [Stmt]) -> Option<&mut Vec<Stmt>> {
    for s in body {
        match s {
            Stmt::For { body, .. } => return Some(body),
            Stmt::Repeat { body, .. } | Stmt::Block { body, .. } => {
                if let Some(b) = first_stage_loop(body) {
                    return Some(b);
                }
            }
            Stmt::If {
                then, otherwise, ..
            } => {
                if let Some(b) = first_stage_loop(then) {
                    return Some(b);
                }
                if let Some(b) = first_stage_loop(otherwise) {
                    return Some(b);
                }
            }
            _ => {}
        }
    }
    None
}

/// The program of `model` with `iterate` changed by `edit`.
fn edited_iterate(model: &Accepted, edit: impl FnOnce(&mut Vec<Stmt>)) -> Program {
    let mut p = model.program.clone();
    let f = p.layout.iterate.0;
    edit(&mut p.functions[f].body);
    p
}

/// `x[0][col] = value`: a statement to push into a body.
fn store_x0(model: &Accepted, col: usize, value: Atom) -> Stmt {
    Stmt::Store(
        Place {
            array: model.program.layout.x,
            stage: StageIndex::Fixed(0),
            col: col.into(),
        },
        value,
    )
}

/// Every consumer refuses `bad`, each with an error that says `says`.
fn refused_by_all(model: &Accepted, bad: &Program, says: &str) {
    let rust = rust::emit_module(bad, "bad.toml")
        .map(|_| ())
        .map_err(|e| e.to_string());
    let defaults = param_values(&model.problem, &default_params(&model.problem));
    let c = c::emit(bad, &defaults, &c::Config::new("bad.toml"))
        .map(|_| ())
        .map_err(|e| e.to_string());
    let interp = Machine::new(bad).map(|_| ()).map_err(|e| e.to_string());
    let validate = bad.validate().map_err(|e| e.to_string());
    for (who, result) in [
        ("Program::validate", validate),
        ("the interpreter", interp),
        ("the Rust emitter", rust),
        ("the C emitter", c),
    ] {
        match result {
            Ok(()) => panic!("{who} accepts a program with {says}"),
            Err(e) => assert!(e.contains(says), "{who}: {e}"),
        }
    }
}

#[test]
fn the_described_programs_are_valid() {
    for name in ["ardrone_axis", "ardrone_planar", "masses"] {
        for unroll_horizon in [false, true] {
            let path = format!(
                "{}/../generated/models/{name}.toml",
                env!("CARGO_MANIFEST_DIR")
            );
            let options = fastmpc_codegen::describe::Options {
                unroll_horizon,
                ..Default::default()
            };
            // pipeline::load validates too; the call says what is tested.
            let model = pipeline::load(path, options).expect("a shipped spec");
            model
                .program
                .validate()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}

#[test]
fn a_break_inside_a_stage_loop_is_refused() {
    let model = axis();
    let bad = edited_iterate(&model, |body| {
        first_stage_loop(body)
            .expect("iterate has a stage loop")
            .push(Stmt::Break)
    });
    refused_by_all(&model, &bad, "a Break inside a stage or element loop");
}

#[test]
fn a_break_outside_any_repeat_is_refused() {
    let model = axis();
    let bad = edited_iterate(&model, |body| body.push(Stmt::Break));
    refused_by_all(&model, &bad, "a Break outside any Repeat");
}

#[test]
fn an_array_out_of_range_is_refused() {
    let model = axis();
    let arrays = model.program.arrays.len();
    let bad = edited_iterate(&model, |body| {
        body.push(Stmt::Store(
            Place {
                array: ArrayId(arrays),
                stage: StageIndex::Fixed(0),
                col: 0.into(),
            },
            Atom::Num(1.0),
        ))
    });
    refused_by_all(&model, &bad, &format!("array {arrays} does not exist"));
}

#[test]
fn a_column_past_the_array_is_refused() {
    let model = axis();
    let width = model.program.arrays[model.program.layout.x.0].width;
    let store = store_x0(&model, width, Atom::Num(1.0));
    let bad = edited_iterate(&model, |body| body.push(store));
    refused_by_all(&model, &bad, "is outside its");
}

#[test]
fn a_loop_variable_out_of_scope_is_refused() {
    let model = axis();
    let x = model.program.layout.x;
    let bad = edited_iterate(&model, |body| {
        body.push(Stmt::Let(
            1_000_000,
            Op::Load(Place {
                array: x,
                stage: StageIndex::Loop {
                    var: LoopId(0),
                    offset: 0,
                },
                col: 0.into(),
            }),
        ))
    });
    refused_by_all(&model, &bad, "does not name the innermost stage loop");
}

#[test]
fn a_temporary_read_before_it_is_defined_is_refused() {
    let model = axis();
    let store = store_x0(&model, 0, Atom::Temp(999_999));
    let bad = edited_iterate(&model, |body| body.insert(0, store));
    refused_by_all(&model, &bad, "t999999 is read before it is defined");
}

#[test]
fn the_iteration_count_outside_solve_is_refused() {
    let model = axis();
    let max = model.program.max_iterations;
    let bad = edited_iterate(&model, |body| {
        body.push(Stmt::Repeat {
            count: Count::Iterations { max },
            body: vec![Stmt::Comment("nothing".into())],
        })
    });
    refused_by_all(
        &model,
        &bad,
        "only the solve function may run the caller's iteration count",
    );
}

#[test]
fn a_call_cycle_is_refused() {
    let model = axis();
    let iterate = model.program.layout.iterate;
    let bad = edited_iterate(&model, |body| body.push(Stmt::Call(iterate)));
    refused_by_all(&model, &bad, "the functions call each other in a cycle");
}

#[test]
fn a_constant_that_is_not_finite_is_refused() {
    let model = axis();
    let store = store_x0(&model, 0, Atom::Num(f64::NAN));
    let bad = edited_iterate(&model, |body| body.push(store));
    refused_by_all(&model, &bad, "the constant NaN is not finite");
}
