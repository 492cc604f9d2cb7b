//! The generated API described once for both emitters: its constants and
//! their docs (so the Rust module's `pub const NX: usize` and the C
//! header's `#define <PREFIX>_NX` are the same numbers under the same
//! names), and the [`Api`]: the fields of the parameters and the status,
//! the codes a usable solve ends with, and the sums of `target_state`. The
//! docs differ only where they name a language's own symbols.

use crate::describe::ir::{ArrayId, ParamKind, ParamShape, Program, ScalarId};
use crate::spec::problem::{Precision, StatusCode};

/// A constant's value, and how C spells it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A small count: `usize` in Rust, a plain integer in C.
    Count(usize),
    /// A count that may be large: `usize` in Rust, `unsigned long` (`UL`) in C.
    Large(usize),
    /// A real of the solver's precision (`f64`/`double` or `f32`/`float`).
    Real(f64),
}

/// Where the Rust module declares a constant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Sizes and settings, at the top of the module.
    Sizes,
    /// Beside `Params`, whose fields it counts.
    Params,
}

/// One constant of the generated API.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    /// Its name, without the C prefix.
    pub name: &'static str,
    pub value: Value,
    pub group: Group,
    /// Its doc comment in the Rust module; `None`: C only.
    pub rust_doc: Option<&'static str>,
    /// Its comment in the C header; `None`: Rust only.
    pub c_doc: Option<&'static str>,
}

/// The constants of `p`'s API, in the order both emitters print them.
pub fn constants(p: &Program) -> Vec<Constant> {
    use Group::*;
    use Value::*;
    let both = |name, value, group, rust, c| Constant {
        name,
        value,
        group,
        rust_doc: Some(rust),
        c_doc: Some(c),
    };
    let c_only = |name, value, c| Constant {
        name,
        value,
        group: Sizes,
        rust_doc: None,
        c_doc: Some(c),
    };
    let same = |name, value, doc| both(name, value, Sizes, doc, doc);
    let l = &p.layout;
    let bounds = p.params.iter().filter(|par| par.kind.is_bound()).count();
    let param_values = p.params.iter().map(|par| par.shape.total_len()).sum();
    let slack_width = l.slack.map_or(0, |a| p.arrays[a.0].width);
    vec![
        same(
            "NX",
            Count(p.nx),
            "States (stacked axes, input-rate form included).",
        ),
        same(
            "NU",
            Count(p.nu),
            "Decisions per stage (input changes in input-rate form).",
        ),
        both(
            "NY",
            Count(p.ny),
            Sizes,
            "Outputs (rows of `C`).",
            "Outputs (rows of C).",
        ),
        same("HORIZON", Count(p.horizon), "Prediction horizon T."),
        both(
            "N_TERMINAL",
            Count(p.n_terminal),
            Sizes,
            "Terminal equalities `EF x(T) = eF`.",
            "Terminal equalities EF x(T) = eF.",
        ),
        both(
            "ITERATIONS",
            Count(p.iterations),
            Sizes,
            "Newton iterations of `solve`.",
            "Newton iterations of the solve function.",
        ),
        both(
            "MAX_ITERATIONS",
            Count(p.max_iterations),
            Sizes,
            "Most Newton iterations `solve_with_iterations` runs.",
            "Most Newton iterations the solve_iterations function runs.",
        ),
        same("KAPPA", Real(p.kappa), "Barrier weight."),
        both(
            "GAP_BOUND",
            Real(p.gap_bound),
            Sizes,
            "`kappa * p`: bound on the suboptimality of the barrier solution.",
            "kappa * p: bound on the suboptimality of the barrier solution.",
        ),
        both(
            "PRIMAL_TOLERANCE",
            Real(p.primal_tolerance),
            Sizes,
            "Largest `||r_p||` of a returned point whose status is `Ok` (else `PrimalResidual`).",
            "Largest ||r_p|| of a returned point whose status is OK (else PRIMAL_RESIDUAL).",
        ),
        same(
            "FLOPS_PER_ITERATION",
            Large(p.flops(l.iterate)),
            "Floating-point operations of one Newton iteration (one line-search trial).",
        ),
        both(
            "FLOPS_PER_SOLVE",
            Large(p.flops(l.solve)),
            Sizes,
            "Floating-point operations of one `solve` with `ITERATIONS` iterations.",
            "Floating-point operations of one solve with ITERATIONS iterations.",
        ),
        both(
            "WORKSPACE_BYTES",
            Large(p.workspace_bytes()),
            Sizes,
            "Size of the workspace (`Solver`) in bytes.",
            match p.precision {
                Precision::F64 => {
                    "Size of the workspace struct in bytes (doubles only, no padding)."
                }
                Precision::F32 => {
                    "Size of the workspace struct in bytes (floats only, no padding)."
                }
            },
        ),
        both(
            "N_BOUNDS",
            Count(bounds),
            Params,
            "Run-time box bounds, as fields of `Params`.",
            "Run-time box bounds in the params.",
        ),
        c_only(
            "N_PARAM_VALUES",
            Count(param_values),
            match p.precision {
                Precision::F64 => {
                    "Doubles in the params, in the order of the params_from_values function."
                }
                Precision::F32 => {
                    "Floats in the params, in the order of the params_from_values function."
                }
            },
        ),
        both(
            "SLACK_WIDTH",
            Count(slack_width),
            Sizes,
            "Columns of `Solver::slacks` per stage (soft rows of the widest stage).",
            "Columns of the slacks accessor per stage (soft rows of the widest stage).",
        ),
    ]
}

/// What of the model, the weights and the reference the solver takes at
/// run time (issue 20), for both emitters' module docs; empty when nothing.
pub fn runtime_summary(p: &Program) -> String {
    let mut parts = Vec::new();
    for par in &p.params {
        let staged = matches!(par.shape, ParamShape::Staged { .. });
        match par.kind {
            ParamKind::ModelA | ParamKind::ModelB => parts.push(format!(
                "`{}` ({})",
                par.name,
                if staged {
                    "one per dynamics step k = 0..T-1"
                } else {
                    "one per solve"
                }
            )),
            ParamKind::Weight => parts.push(format!("`{}` (a diagonal)", par.name)),
            ParamKind::Target if staged => {
                parts.push("`target` (one state per stage k = 1..T)".into())
            }
            _ => {}
        }
    }
    if parts.is_empty() {
        return String::new();
    }
    format!(
        "Run-time model and cost: {}. The entries the spec fixes are folded into the code and its structural zeros skipped; the run-time entries are read from the params at every solve, and a solve refuses (InvalidParams) a run-time A or B that is not 0 outside its pattern, or a weight that is not > 0 where the spec's is > 0 and 0 where it is 0. The eq. 10 helper target_state uses the nominal A.",
        parts.join(", ")
    )
}

/// The public skeleton of a generated solver, described once: what the
/// Rust emitter renders with `quote!` and the C templates lay out. A field,
/// a status entry or a summed term added here appears in both languages.
#[derive(Debug, Clone, PartialEq)]
pub struct Api {
    /// The fields of `Params` (`<prefix>_params`), in declaration order.
    pub params: Vec<ParamField>,
    /// The fields of `Status` (`<prefix>_status`), in declaration order.
    pub status: Vec<StatusField>,
    /// The codes with which the first input may be applied (`is_good`).
    pub usable_codes: Vec<StatusCode>,
    /// The solution's accessors, in declaration order.
    pub accessors: Vec<Accessor>,
    pub target_state: TargetState,
}

/// One accessor of the solution: a copy of stages of a workspace array,
/// `out[k][i] = array[first_stage + k][i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Accessor {
    pub name: &'static str,
    /// The C function's output parameter.
    pub output: &'static str,
    /// Its doc comment in Rust.
    pub rust_doc: &'static str,
    /// Its comment in C; `{PREFIX}` and `{prefix}` stand for the C prefix.
    pub c_doc: &'static str,
    /// The array it copies; `None` where the spec has none (no terminal
    /// rows, no soft rows): the copy is empty.
    pub array: Option<ArrayId>,
    pub first_stage: usize,
    pub stages: Stages,
    /// Its width, an API constant's name.
    pub width: &'static str,
    /// Whether C writes it into a pointer, stage-major (its length may be 0).
    pub c_flat: bool,
}

/// How many stages an [`Accessor`] copies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stages {
    /// One: the accessor returns a vector.
    One,
    /// `HORIZON` stages.
    Horizon,
    /// `HORIZON + 1` stages (0..=T).
    HorizonAndFinal,
}

/// One field of the parameters: an array of the solver's reals (no
/// dimensions: a scalar).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamField {
    /// The IR name (C appends `_` to a keyword).
    pub name: String,
    /// Its doc line, without the closing full stop.
    pub doc: String,
    /// The dimensions, outermost first (a staged field's stages first).
    pub dims: Vec<usize>,
    /// Whether it is a run-time bound (`Params::bounds_mut`, `<prefix>_bound`).
    pub bound: bool,
}

/// One field of the status and where `status()` reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusField {
    pub name: &'static str,
    pub value: StatusValue,
    /// Its doc comment in Rust; a `\n` starts another `///` line.
    pub rust_doc: &'static str,
    /// Its comment in C; `{PREFIX}` and `{prefix}` stand for the C prefix
    /// in upper and in given case.
    pub c_doc: &'static str,
}

/// What a status field holds, read from the workspace scalar the layout
/// names (stored as the solver's real) or from an API constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StatusValue {
    /// A count: `u32` in Rust, `unsigned int` in C.
    Count(ScalarId),
    /// A real of the solver's precision.
    Real(ScalarId),
    /// A flag stored as 0 or 1: `bool` in Rust, `int` in C (`> 0.5`).
    Flag(ScalarId),
    /// A [`StatusCode`]'s value: the enum in Rust, `int` in C.
    Code(ScalarId),
    /// A real constant of the API ([`constants`]), by name.
    Constant(&'static str),
}

/// `target_state` (eq. 10): `xs[i]` is the sum, term after term in
/// [`TargetState::terms`] order and `j` upwards in each, of
/// `matrix[i][offset + j] * argument[j]`, from 0. Both languages loop over
/// these terms, so they sum in the same order by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetState {
    /// The constant matrix (`[I - A; C]`'s least-squares inverse), by name.
    pub matrix: &'static str,
    /// The arguments in signature order: name and length constant.
    pub arguments: Vec<(&'static str, &'static str)>,
    pub terms: Vec<TargetTerm>,
}

/// One sum of [`TargetState`]: `argument` against the matrix's columns
/// from `offset` (an API constant's name; `None`: 0).
#[derive(Debug, Clone, PartialEq)]
pub struct TargetTerm {
    pub argument: &'static str,
    pub len: &'static str,
    pub offset: Option<&'static str>,
}

impl Api {
    /// The API of `p`.
    pub fn of(p: &Program) -> Api {
        let l = &p.layout;
        let field = |name, value, rust_doc, c_doc| StatusField {
            name,
            value,
            rust_doc,
            c_doc,
        };
        use StatusValue::*;
        Api {
            params: p
                .params
                .iter()
                .map(|par| ParamField {
                    name: par.name.clone(),
                    doc: par.doc.clone(),
                    dims: param_dims(&par.shape),
                    bound: par.kind.is_bound(),
                })
                .collect(),
            status: vec![
                field(
                    "iterations",
                    Count(l.status_iterations),
                    "Newton iterations done.",
                    "Newton iterations done.",
                ),
                field(
                    "primal_residual",
                    Real(l.status_primal),
                    "`||r_p||` at the returned point.",
                    "||r_p|| at the returned point.",
                ),
                field(
                    "dual_residual",
                    Real(l.status_dual),
                    "`||(r_d, r_s)||` at the returned point.",
                    "||(r_d, r_s)|| at the returned point.",
                ),
                field(
                    "start_residual",
                    Real(l.status_start),
                    "`||r||` at the starting point of the solve.",
                    "||r|| at the starting point of the solve.",
                ),
                field(
                    "line_search_capped",
                    Flag(l.status_capped),
                    "Whether a line search hit its cap of backtracking steps.",
                    "1 when a line search hit its cap of backtracking steps, else 0.",
                ),
                field(
                    "gap_bound",
                    Constant("GAP_BOUND"),
                    "`kappa * p`, the bound on suboptimality at convergence.",
                    "kappa * p, the bound on suboptimality at convergence.",
                ),
                field(
                    "finite",
                    Flag(l.status_finite),
                    "Whether the solution (z, s, nu) is finite.",
                    "1 when the solution (z, s, nu) is finite, else 0.",
                ),
                field(
                    "factored",
                    Flag(l.status_factored),
                    "Whether every iteration's factorisation gave a direction\n(a pivot that is not positive gives none: that iteration did not move).",
                    "1 when every iteration's factorisation gave a direction, else 0.",
                ),
                field(
                    "code",
                    Code(l.status_code),
                    "How the solve ended.",
                    "One of the {PREFIX}_STATUS_* codes ({prefix}_status_code).",
                ),
            ],
            usable_codes: StatusCode::ALL
                .into_iter()
                .filter(|c| c.is_usable())
                .collect(),
            accessors: accessors(p),
            target_state: TargetState {
                matrix: "TARGET_MATRIX",
                arguments: vec![("setpoint", "NY"), ("w", "NX")],
                terms: vec![
                    TargetTerm {
                        argument: "w",
                        len: "NX",
                        offset: None,
                    },
                    TargetTerm {
                        argument: "setpoint",
                        len: "NY",
                        offset: Some("NX"),
                    },
                ],
            },
        }
    }
}

/// The accessors of `p`'s solution.
fn accessors(p: &Program) -> Vec<Accessor> {
    let l = &p.layout;
    let accessor =
        |name, output, rust_doc, c_doc, array, first_stage, stages, width, c_flat| Accessor {
            name,
            output,
            rust_doc,
            c_doc,
            array,
            first_stage,
            stages,
            width,
            c_flat,
        };
    use Stages::*;
    vec![
        accessor(
            "first_input",
            "du0",
            "The first decision du(0), to apply now.",
            "The first decision du(0), to apply now.",
            Some(l.du),
            0,
            One,
            "NU",
            false,
        ),
        accessor(
            "inputs",
            "du",
            "Decisions du(0..T).",
            "Decisions du(0..T).",
            Some(l.du),
            0,
            Horizon,
            "NU",
            false,
        ),
        accessor(
            "states",
            "x",
            "Predicted states x(1..=T).",
            "Predicted states x(1..=T).",
            Some(l.x),
            1,
            Horizon,
            "NX",
            false,
        ),
        accessor(
            "multipliers",
            "nu",
            "Multipliers of the dynamics rows, block k for x(k+1) = A x(k) + B du(k) + w.",
            "Multipliers of the dynamics rows, block k for x(k+1) = A x(k) + B du(k) + w.",
            Some(l.nu),
            0,
            Horizon,
            "NX",
            false,
        ),
        accessor(
            "terminal_multipliers",
            "nu_terminal",
            "Multipliers of the terminal equalities.",
            "Multipliers of the terminal equalities: {PREFIX}_N_TERMINAL values into nu_terminal.",
            l.nu_terminal,
            0,
            One,
            "N_TERMINAL",
            true,
        ),
        accessor(
            "slacks",
            "slacks",
            "Slacks of the soft rows per stage 0..=T (the first `SOFT_ROWS[k]` of each).",
            "Slacks of the soft rows per stage 0..=T: ({PREFIX}_HORIZON + 1) * {PREFIX}_SLACK_WIDTH values into slacks, stage-major; the first {prefix}_SOFT_ROWS[k] of stage k are in use.",
            l.slack,
            0,
            HorizonAndFinal,
            "SLACK_WIDTH",
            true,
        ),
    ]
}

/// A parameter's dimensions, outermost first.
fn param_dims(shape: &ParamShape) -> Vec<usize> {
    match shape {
        ParamShape::Scalar => vec![],
        ParamShape::Vector(n) => vec![*n],
        ParamShape::Staged { stages, dims } => {
            let mut d = vec![*stages];
            d.extend(dims);
            d
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::{Options, describe};
    use crate::test_models::model;

    /// `target_state`'s sums read every column of its matrix once, left to
    /// right, and each argument over its whole length.
    #[test]
    fn target_state_sums_every_column_once_in_order() {
        let p = describe(&model("ardrone_axis"), Options::default()).expect("describes");
        let count = |name: &str| match constants(&p).into_iter().find(|c| c.name == name) {
            Some(Constant {
                value: Value::Count(n),
                ..
            }) => n,
            other => panic!("`{name}` is not a count constant: {other:?}"),
        };
        let t = Api::of(&p).target_state;
        let matrix = p
            .consts
            .iter()
            .find(|c| c.name == t.matrix)
            .expect("matrix");
        let mut column = 0;
        for term in &t.terms {
            assert_eq!(term.offset.map_or(0, count), column, "{term:?}");
            let (_, len) = t
                .arguments
                .iter()
                .find(|(a, _)| *a == term.argument)
                .expect("argument");
            assert_eq!(*len, term.len, "{term:?}");
            column += count(term.len);
        }
        assert_eq!(column, matrix.rows[0].len());
    }
}
