//! The template data of the C folder: the names, sizes, constants, fields
//! and printed kernel bodies the skeletons in `templates/c/` are filled with.

use std::fmt::Write as _;

use serde::Serialize;

use super::body::function_body;
use super::{CReal, Config, STRICT_FLAGS, c_name, c_real, comment_text, internal};
use crate::describe::interp::ParamValues;
use crate::describe::ir::*;
use crate::emit::api::{self, Api, ParamField, StatusValue};
use crate::error::Error;
use crate::spec::problem::{Precision, StatusCode};

/// What every template of the folder is rendered with.
#[derive(Serialize)]
pub(super) struct Model {
    name: String,
    prefix: String,
    upper: String,
    source: String,
    /// ` --prefix <prefix>` when it is not the spec's name (for the regeneration command).
    prefix_option: String,
    version: &'static str,
    /// The floating-point type (`double`, `float`), its literal suffix and `<math.h>` names.
    real: CReal,
    /// ` --precision f32` when it is not the default (for the regeneration command).
    precision_option: String,
    /// `(double)` before a printed float in the example (printf's `...` would promote it).
    print_cast: &'static str,
    strict_flags: String,
    /// How the Newton system is solved ([`crate::spec::problem::Factorization::summary`]).
    factorization: String,
    /// What arrives at run time of the model and the cost ([`crate::emit::api::runtime_summary`]).
    runtime: String,
    macros: Vec<Macro>,
    consts: Vec<ConstC>,
    soft_rows: String,
    params: Vec<Field>,
    bounds: Vec<String>,
    default_params: String,
    params_from_values: String,
    params_to_values: String,
    arrays: Vec<Field>,
    scalars: Vec<Field>,
    private_functions: Vec<FunctionC>,
    public_functions: Vec<FunctionC>,
    solve_doc: String,
    solve_body: String,
    layout: LayoutC,
    status: Vec<StatusFieldC>,
    status_codes: Vec<StatusCodeC>,
    /// The C names of the codes with which the first input may be applied.
    usable_codes: Vec<&'static str>,
    accessors: Vec<AccessorC>,
    target: TargetC,
}

#[derive(Serialize)]
struct Macro {
    name: String,
    value: String,
    doc: String,
}

#[derive(Serialize)]
struct ConstC {
    name: String,
    doc: String,
    rows: usize,
    cols: usize,
    init: String,
}

/// A struct field: `double name[d0][d1]...;` (no dims: a scalar).
#[derive(Serialize)]
struct Field {
    name: String,
    doc: String,
    dims: Vec<usize>,
}

#[derive(Serialize)]
struct FunctionC {
    name: String,
    doc: String,
    body: String,
}

#[derive(Serialize)]
struct LayoutC {
    x: String,
    du: String,
    nu: String,
    nu_terminal: Option<String>,
    slack: Option<String>,
    slack_width: usize,
    params_ok: String,
}

/// A field of the status struct: `ty name;`, and `value` the expression
/// `<prefix>_last_status` sets it to.
#[derive(Serialize)]
struct StatusFieldC {
    name: &'static str,
    ty: &'static str,
    doc: String,
    value: String,
}

/// One status code: `<PREFIX>_STATUS_<NAME> = value`.
#[derive(Serialize)]
struct StatusCodeC {
    name: String,
    value: u8,
    doc: String,
}

/// An accessor ([`api::Accessor`]): `void name(const ws *ws, declaration)`
/// copying `target = source` over `k` below `stages` (when staged) and `i`
/// below `width`; no `source`: the spec has no such array (nothing copied).
#[derive(Serialize)]
struct AccessorC {
    name: String,
    /// Its comment in the header, `/* ... */` included.
    comment: String,
    output: &'static str,
    declaration: String,
    stages: Option<String>,
    width: String,
    target: String,
    source: Option<String>,
}

/// `target_state` ([`api::TargetState`]): its parameters as declared, the
/// matrix's C name and the sums in order.
#[derive(Serialize)]
struct TargetC {
    arguments: Vec<String>,
    matrix: String,
    terms: Vec<TargetTermC>,
}

/// `acc += matrix[i][column] * argument[j]` for `j` below `len`.
#[derive(Serialize)]
struct TargetTermC {
    argument: &'static str,
    len: String,
    column: String,
}

impl Model {
    pub(super) fn new(
        p: &Program,
        defaults: &ParamValues,
        config: &Config,
        prefix: &str,
    ) -> Result<Model, Error> {
        let upper = prefix.to_ascii_uppercase();
        let api = Api::of(p);
        let l = &p.layout;
        let array = |a: ArrayId| c_name(&p.arrays[a.0].name);
        let scalar = |s: ScalarId| c_name(&p.scalars[s.0].name);
        let slack_width = l.slack.map_or(0, |a| p.arrays[a.0].width);
        let bounds: Vec<String> = api
            .params
            .iter()
            .filter(|f| f.bound)
            .map(|f| c_name(&f.name))
            .collect();
        let macros = api::constants(p)
            .into_iter()
            .filter_map(|c| {
                let doc = c.c_doc?;
                let value = match c.value {
                    api::Value::Count(n) => Ok(n.to_string()),
                    api::Value::Large(n) => Ok(format!("{n}UL")),
                    api::Value::Real(x) => c_real(x, p.precision),
                };
                Some(value.map(|value| Macro {
                    name: format!("{upper}_{}", c.name),
                    value,
                    doc: doc.into(),
                }))
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let consts = p
            .consts
            .iter()
            .map(|c| {
                // Rectangular and non-empty: Program::validate checked.
                let cols = c.rows[0].len();
                let rows = c
                    .rows
                    .iter()
                    .map(|r| {
                        let es = r
                            .iter()
                            .map(|&x| c_real(x, p.precision))
                            .collect::<Result<Vec<_>, _>>()?;
                        Ok(format!("{{{}}}", es.join(", ")))
                    })
                    .collect::<Result<Vec<_>, Error>>()?;
                Ok(ConstC {
                    name: format!("{prefix}_{}", c.name),
                    doc: comment_text(&c.doc),
                    rows: c.rows.len(),
                    cols,
                    init: rows.join(",\n    "),
                })
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let field = |name: &str, doc: &str, dims: Vec<usize>| Field {
            name: c_name(name),
            doc: comment_text(doc),
            dims,
        };
        let params = api
            .params
            .iter()
            .map(|f| field(&f.name, &f.doc, f.dims.clone()))
            .collect::<Vec<_>>();
        let arrays = p
            .arrays
            .iter()
            .map(|a| field(&a.name, &a.doc, vec![a.stages, a.width]))
            .collect::<Vec<_>>();
        let scalars = p
            .scalars
            .iter()
            .map(|s| field(&s.name, &s.doc, vec![]))
            .collect::<Vec<_>>();

        let mut public_functions = Vec::new();
        let mut private_functions = Vec::new();
        for (i, f) in p.functions.iter().enumerate() {
            if FunctionId(i) == l.solve {
                continue;
            }
            let fc = FunctionC {
                name: format!("{prefix}_{}", f.name),
                doc: comment_text(&f.doc),
                body: function_body(p, prefix, &f.body)?,
            };
            if f.public {
                public_functions.push(fc);
            } else {
                private_functions.push(fc);
            }
        }
        let solve = p.function(l.solve);
        let real = CReal::of(p.precision);
        let status = api
            .status
            .iter()
            .map(|f| {
                let ws = |s: ScalarId| format!("ws->{}", scalar(s));
                let (ty, value) = match f.value {
                    StatusValue::Count(s) => ("unsigned int", format!("(unsigned int){}", ws(s))),
                    StatusValue::Real(s) => (real.ty, ws(s)),
                    StatusValue::Flag(s) => ("int", format!("{} > 0.5{}", ws(s), real.suffix)),
                    StatusValue::Code(s) => ("int", format!("(int){}", ws(s))),
                    StatusValue::Constant(c) => (real.ty, format!("{upper}_{c}")),
                };
                StatusFieldC {
                    name: f.name,
                    ty,
                    doc: f
                        .c_doc
                        .replace("{PREFIX}", &upper)
                        .replace("{prefix}", prefix),
                    value,
                }
            })
            .collect();
        let accessors = api
            .accessors
            .iter()
            .map(|a| {
                let width = format!("{upper}_{}", a.width);
                let stages = match a.stages {
                    api::Stages::One => None,
                    api::Stages::Horizon => Some(format!("{upper}_HORIZON")),
                    api::Stages::HorizonAndFinal => Some(format!("{upper}_HORIZON + 1")),
                };
                let out = a.output;
                let declaration = match (a.c_flat, &stages) {
                    (true, _) => format!("{} *{out}", real.ty),
                    (false, None) => format!("{} {out}[{width}]", real.ty),
                    (false, Some(s)) => format!("{} {out}[{s}][{width}]", real.ty),
                };
                let target = match (a.c_flat, &stages) {
                    (true, Some(_)) => format!("{out}[k * {width} + i]"),
                    (false, Some(_)) => format!("{out}[k][i]"),
                    (_, None) => format!("{out}[i]"),
                };
                let stage = match (&stages, a.first_stage) {
                    (None, first) => first.to_string(),
                    (Some(_), 0) => "k".to_string(),
                    (Some(_), first) => format!("k + {first}"),
                };
                let doc = a
                    .c_doc
                    .replace("{PREFIX}", &upper)
                    .replace("{prefix}", prefix);
                AccessorC {
                    name: format!("{prefix}_{}", a.name),
                    // One line when it fits, else a wrapped block.
                    comment: if doc.len() <= 94 {
                        format!("/* {} */", comment_text(&doc))
                    } else {
                        let block = wrap_comment(&doc);
                        format!("/*\n{} */", block.trim_start_matches(" *\n"))
                    },
                    output: out,
                    declaration,
                    stages,
                    width,
                    target,
                    source: a.array.map(|id| format!("ws->{}[{stage}][i]", array(id))),
                }
            })
            .collect();
        let t = &api.target_state;
        let target = TargetC {
            arguments: t
                .arguments
                .iter()
                .map(|(name, len)| format!("const {} {name}[{upper}_{len}]", real.ty))
                .collect(),
            matrix: format!("{prefix}_{}", t.matrix),
            terms: t
                .terms
                .iter()
                .map(|term| TargetTermC {
                    argument: term.argument,
                    len: format!("{upper}_{}", term.len),
                    column: match term.offset {
                        Some(o) => format!("{upper}_{o} + j"),
                        None => "j".into(),
                    },
                })
                .collect(),
        };
        Ok(Model {
            name: p.name.clone(),
            prefix: prefix.to_string(),
            upper,
            source: config.source.clone(),
            prefix_option: if prefix == p.name {
                String::new()
            } else {
                format!(" --prefix {prefix}")
            },
            version: env!("CARGO_PKG_VERSION"),
            real,
            print_cast: match p.precision {
                Precision::F64 => "",
                Precision::F32 => "(double)",
            },
            precision_option: match p.precision {
                Precision::F64 => String::new(),
                other => format!(" --precision {}", other.name()),
            },
            strict_flags: STRICT_FLAGS.join(" "),
            factorization: p.factorization.summary().to_string(),
            runtime: wrap_comment(&crate::emit::api::runtime_summary(p)),
            macros,
            consts,
            soft_rows: l
                .soft_rows
                .iter()
                .map(|n| format!("{n}u"))
                .collect::<Vec<_>>()
                .join(", "),
            bounds,
            default_params: default_initializer(&api.params, defaults, p.precision)?,
            params_from_values: params_copy(&api.params, true),
            params_to_values: params_copy(&api.params, false),
            params,
            arrays,
            scalars,
            private_functions,
            public_functions,
            solve_doc: comment_text(&solve.doc),
            solve_body: function_body(p, prefix, &solve.body)?,
            layout: LayoutC {
                x: array(l.x),
                du: array(l.du),
                nu: array(l.nu),
                nu_terminal: l.nu_terminal.map(array),
                slack: l.slack.map(array),
                slack_width,
                params_ok: scalar(l.params_ok),
            },
            status,
            status_codes: StatusCode::ALL
                .iter()
                .map(|c| StatusCodeC {
                    name: c.c_name().to_string(),
                    value: *c as u8,
                    doc: c.doc().to_string(),
                })
                .collect(),
            usable_codes: api.usable_codes.iter().map(|c| c.c_name()).collect(),
            accessors,
            target,
        })
    }
}

/// The body of `params_from_values` (`from`) or `params_to_values`: every
/// field element in declaration order, last index fastest.
fn params_copy(params: &[ParamField], from: bool) -> String {
    let mut out = String::from("    int n = 0;\n");
    for par in params {
        let dims = &par.dims;
        let index: String = (0..dims.len()).map(|i| format!("[i{i}]")).collect();
        let field = format!("p->{}{index}", c_name(&par.name));
        let copy = if from {
            format!("{field} = values[n++];")
        } else {
            format!("values[n++] = {field};")
        };
        let depth = dims.len();
        for (i, d) in dims.iter().enumerate() {
            let _ = writeln!(
                out,
                "{}for (int i{i} = 0; i{i} < {d}; ++i{i}) {{",
                "    ".repeat(i + 1)
            );
        }
        let _ = writeln!(out, "{}{copy}", "    ".repeat(depth + 1));
        for i in (0..depth).rev() {
            let _ = writeln!(out, "{}}}", "    ".repeat(i + 1));
        }
    }
    out
}

/// A fully braced initializer of the params struct (`-Wmissing-braces`).
fn default_initializer(
    params: &[ParamField],
    defaults: &ParamValues,
    precision: Precision,
) -> Result<String, Error> {
    if defaults.len() != params.len() {
        return Err(internal(format!(
            "{} default parameter values for {} fields",
            defaults.len(),
            params.len()
        )));
    }
    let mut fields = Vec::new();
    for (par, values) in params.iter().zip(defaults) {
        let dims = &par.dims;
        if values.len() != dims.iter().product::<usize>() {
            return Err(internal(format!(
                "default of `{}` has {} values for shape {dims:?}",
                par.name,
                values.len()
            )));
        }
        let name = c_name(&par.name);
        if dims.len() >= 2 {
            // One line per stage (or first index).
            let inner: usize = dims[1..].iter().product();
            let rows = values
                .chunks(inner)
                .map(|c| braced(c, &dims[1..], precision))
                .collect::<Result<Vec<_>, _>>()?;
            fields.push(format!(
                "    {{ /* {name} */
        {}
    }},",
                rows.join(",\n        ")
            ));
        } else {
            fields.push(format!(
                "    {}, /* {name} */",
                braced(values, dims, precision)?
            ));
        }
    }
    Ok(format!("{{\n{}\n}}", fields.join("\n")))
}

fn braced(values: &[f64], dims: &[usize], precision: Precision) -> Result<String, Error> {
    match dims.split_first() {
        None => c_real(values[0], precision),
        Some((_, rest)) => {
            let inner: usize = rest.iter().product();
            let parts = values
                .chunks(inner)
                .map(|c| braced(c, rest, precision))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(format!("{{{}}}", parts.join(", ")))
        }
    }
}

/// `text` as a paragraph of the header's block comment: ` *` and the
/// text in ` * ` lines wrapped at 72 characters, each ending in a newline;
/// empty for no text.
fn wrap_comment(text: &str) -> String {
    let mut lines: Vec<String> = Vec::new();
    for word in text.replace("*/", "* /").split_whitespace() {
        match lines.last_mut() {
            Some(line) if line.len() + 1 + word.len() <= 72 => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    if lines.is_empty() {
        return String::new();
    }
    format!(" *\n * {}\n", lines.join("\n * "))
}
