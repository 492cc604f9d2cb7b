//! The C emitter: the solver description as a C99 folder ready to drop into
//! a firmware tree (`<name>.h`, `<name>.c`, `CMakeLists.txt`, `Makefile`,
//! `example_main.c`, `README.md`).
//!
//! The file skeletons are minijinja templates in `templates/c/`; this module
//! prints the kernel bodies from the [`Program`] and fills the templates with
//! them and with the program's names and sizes. The arithmetic is exactly the
//! program's, one C operation per IR operation, so with `-ffp-contract=off`
//! the C computes bit for bit what the Rust emitter's module computes.

pub mod tools;

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use minijinja::Environment;
use serde::Serialize;

use crate::describe::interp::ParamValues;
use crate::describe::ir::*;
use crate::describe::prune::uses;
use crate::error::Error;

pub use super::folder::{EmittedFile, write_files};
use super::folder::{environment, template_error};

/// The compiler flags the emitted C is written for (and checked with): the
/// warnings the build files pass, and no contraction of `a * b + c` into a
/// fused multiply-add, which would change the rounding.
pub const STRICT_FLAGS: [&str; 7] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-pedantic",
    "-Wshadow",
    "-Wconversion",
    "-ffp-contract=off",
];

/// How to name what is emitted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Config {
    /// Prefix of every C symbol and file name (default: the spec's name).
    /// Two builds of one spec linked into one program (e.g. at -O2 and -O3)
    /// need two prefixes.
    pub prefix: Option<String>,
    /// Where the spec came from, for the "generated from" lines.
    pub source: String,
}

impl Config {
    /// The spec's name as prefix; `source` names the spec file.
    pub fn new(source: impl Into<String>) -> Config {
        Config {
            prefix: None,
            source: source.into(),
        }
    }

    /// Use `prefix` instead of the spec's name.
    pub fn with_prefix(mut self, prefix: impl Into<String>) -> Config {
        self.prefix = Some(prefix.into());
        self
    }
}

/// The C folder for `program`, in memory. `defaults` are the parameters
/// `<prefix>_default_params` fills in (in the order of `program.params`).
pub fn emit(
    program: &Program,
    defaults: &ParamValues,
    config: &Config,
) -> Result<Vec<EmittedFile>, Error> {
    let prefix = config
        .prefix
        .clone()
        .unwrap_or_else(|| program.name.clone());
    check_identifier(&prefix).map_err(|e| Error::Usage(format!("prefix: {e}")))?;
    let model = Model::new(program, defaults, config, &prefix)?;
    let env = environment()?;
    let files = [
        ("c/solver.h", format!("{prefix}.h")),
        ("c/solver.c", format!("{prefix}.c")),
        ("c/CMakeLists.txt", "CMakeLists.txt".to_string()),
        ("c/Makefile", "Makefile".to_string()),
        ("c/example_main.c", "example_main.c".to_string()),
        ("c/README.md", "README.md".to_string()),
    ];
    files
        .into_iter()
        .map(|(template, name)| {
            Ok(EmittedFile {
                contents: render(&env, template, &model)?,
                name,
            })
        })
        .collect()
}

fn render(env: &Environment<'_>, template: &str, model: &Model) -> Result<String, Error> {
    env.get_template(template)
        .and_then(|t| t.render(model))
        .map_err(|e| template_error(template, e))
}

fn internal(message: String) -> Error {
    Error::Internal(format!("the C emitter: {message}"))
}

/// C keywords (C99 and later) that a field name must not be.
const C_KEYWORDS: [&str; 44] = [
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Bool",
    "_Complex",
    "_Imaginary",
    "bool",
    "true",
    "false",
    "alignas",
    "alignof",
    "static_assert",
    "thread_local",
];

fn check_identifier(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid || C_KEYWORDS.contains(&name) {
        return Err(format!(
            "`{name}` cannot name a C symbol: expected letters, digits and `_`, not starting with a digit, and no C keyword"
        ));
    }
    Ok(())
}

/// A C field or variable name for an IR name (a keyword gets a trailing `_`).
fn c_name(name: &str) -> String {
    if C_KEYWORDS.contains(&name) {
        format!("{name}_")
    } else {
        name.to_string()
    }
}

/// A `double` constant that reads back as exactly `x`: Rust's shortest
/// round-trip form (`1.0`, `0.05`, `2.5e-16`, all valid C), negatives in
/// parentheses so they can follow any operator.
pub fn c_double(x: f64) -> Result<String, Error> {
    let text = if x.is_nan() {
        return Err(internal("a NaN constant in the solver description".into()));
    } else if x.is_infinite() {
        "HUGE_VAL".to_string()
    } else {
        format!("{:?}", x.abs())
    };
    Ok(if x.is_sign_negative() {
        format!("(-{text})")
    } else {
        text
    })
}

/// A comment's text, safe inside `/* */`.
fn comment_text(text: &str) -> String {
    text.replace("*/", "* /").replace('\n', " ")
}

// ---- template data -------------------------------------------------------

#[derive(Serialize)]
struct Model {
    name: String,
    prefix: String,
    upper: String,
    source: String,
    /// ` --prefix <prefix>` when it is not the spec's name (for the regeneration command).
    prefix_option: String,
    version: &'static str,
    strict_flags: String,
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
    target: Option<TargetC>,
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
    status_primal: String,
    status_dual: String,
    status_start: String,
    status_capped: String,
    status_finite: String,
    status_iterations: String,
}

#[derive(Serialize)]
struct TargetC {
    name: String,
}

impl Model {
    fn new(
        p: &Program,
        defaults: &ParamValues,
        config: &Config,
        prefix: &str,
    ) -> Result<Model, Error> {
        let upper = prefix.to_ascii_uppercase();
        for name in p
            .arrays
            .iter()
            .map(|a| &a.name)
            .chain(p.scalars.iter().map(|s| &s.name))
            .chain(p.params.iter().map(|s| &s.name))
            .chain(p.consts.iter().map(|s| &s.name))
            .chain(p.functions.iter().map(|s| &s.name))
        {
            check_identifier(&c_name(name)).map_err(internal)?;
        }
        let l = &p.layout;
        let array = |a: ArrayId| c_name(&p.arrays[a.0].name);
        let scalar = |s: ScalarId| c_name(&p.scalars[s.0].name);
        let slack_width = l.slack.map_or(0, |a| p.arrays[a.0].width);
        let int = |name: &str, v: usize, doc: &str| Macro {
            name: format!("{upper}_{name}"),
            value: v.to_string(),
            doc: doc.into(),
        };
        let long = |name: &str, v: usize, doc: &str| Macro {
            name: format!("{upper}_{name}"),
            value: format!("{v}UL"),
            doc: doc.into(),
        };
        let bounds: Vec<String> = p
            .params
            .iter()
            .filter(|par| par.name.starts_with("lower_") || par.name.starts_with("upper_"))
            .map(|par| c_name(&par.name))
            .collect();
        let macros = vec![
            int(
                "NX",
                p.nx,
                "States (stacked axes, input-rate form included).",
            ),
            int(
                "NU",
                p.nu,
                "Decisions per stage (input changes in input-rate form).",
            ),
            int("NY", p.ny, "Outputs (rows of C)."),
            int("HORIZON", p.horizon, "Prediction horizon T."),
            int(
                "N_TERMINAL",
                p.n_terminal,
                "Terminal equalities EF x(T) = eF.",
            ),
            int(
                "ITERATIONS",
                p.iterations,
                "Newton iterations of the solve function.",
            ),
            int(
                "MAX_ITERATIONS",
                p.max_iterations,
                "Most Newton iterations the solve_iterations function runs.",
            ),
            Macro {
                name: format!("{upper}_KAPPA"),
                value: c_double(p.kappa)?,
                doc: "Barrier weight.".into(),
            },
            Macro {
                name: format!("{upper}_GAP_BOUND"),
                value: c_double(p.gap_bound)?,
                doc: "kappa * p: bound on the suboptimality of the barrier solution.".into(),
            },
            long(
                "FLOPS_PER_ITERATION",
                p.flops(l.iterate),
                "Floating-point operations of one Newton iteration (one line-search trial).",
            ),
            long(
                "FLOPS_PER_SOLVE",
                p.flops(l.solve),
                "Floating-point operations of one solve with ITERATIONS iterations.",
            ),
            long(
                "WORKSPACE_BYTES",
                p.workspace_bytes(),
                "Size of the workspace struct in bytes (doubles only, no padding).",
            ),
            int(
                "N_BOUNDS",
                bounds.len(),
                "Run-time box bounds in the params.",
            ),
            int(
                "N_PARAM_VALUES",
                p.params
                    .iter()
                    .map(|par| param_dims(&par.shape).iter().product::<usize>())
                    .sum(),
                "Doubles in the params, in the order of the params_from_values function.",
            ),
            int(
                "SLACK_WIDTH",
                slack_width,
                "Columns of the slacks accessor per stage (soft rows of the widest stage).",
            ),
        ];
        let consts = p
            .consts
            .iter()
            .map(|c| {
                let cols = c.rows.first().map_or(0, |r| r.len());
                if c.rows.is_empty() || cols == 0 {
                    return Err(internal(format!("constant `{}` is empty", c.name)));
                }
                let rows = c
                    .rows
                    .iter()
                    .map(|r| {
                        let es = r
                            .iter()
                            .map(|&x| c_double(x))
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
        let field = |name: &str, doc: &str, dims: Vec<usize>| -> Result<Field, Error> {
            if dims.contains(&0) {
                return Err(internal(format!("`{name}` has a zero-length dimension")));
            }
            Ok(Field {
                name: c_name(name),
                doc: comment_text(doc),
                dims,
            })
        };
        let params = p
            .params
            .iter()
            .map(|par| field(&par.name, &par.doc, param_dims(&par.shape)))
            .collect::<Result<Vec<_>, _>>()?;
        let arrays = p
            .arrays
            .iter()
            .map(|a| field(&a.name, &a.doc, vec![a.stages, a.width]))
            .collect::<Result<Vec<_>, _>>()?;
        let scalars = p
            .scalars
            .iter()
            .map(|s| field(&s.name, &s.doc, vec![]))
            .collect::<Result<Vec<_>, _>>()?;

        let printer = Printer { p, prefix };
        let mut public_functions = Vec::new();
        let mut private_functions = Vec::new();
        for (i, f) in p.functions.iter().enumerate() {
            if FunctionId(i) == l.solve {
                continue;
            }
            let fc = FunctionC {
                name: format!("{prefix}_{}", f.name),
                doc: comment_text(&f.doc),
                body: printer.function_body(&f.body, false)?,
            };
            if f.public {
                public_functions.push(fc);
            } else {
                private_functions.push(fc);
            }
        }
        let solve = p.function(l.solve);
        let target = p
            .consts
            .iter()
            .find(|c| c.name == "TARGET_MATRIX")
            .map(|c| TargetC {
                name: format!("{prefix}_{}", c.name),
            });
        if let Some(c) = p.consts.iter().find(|c| c.name == "TARGET_MATRIX")
            && (c.rows.len() != p.nx || c.rows[0].len() != p.nx + p.ny)
        {
            return Err(internal("TARGET_MATRIX is not NX x (NX + NY)".into()));
        }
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
            strict_flags: STRICT_FLAGS.join(" "),
            macros,
            consts,
            soft_rows: l
                .soft_rows
                .iter()
                .map(|n| format!("{n}u"))
                .collect::<Vec<_>>()
                .join(", "),
            bounds,
            default_params: default_initializer(p, defaults)?,
            params_from_values: params_copy(p, true),
            params_to_values: params_copy(p, false),
            params,
            arrays,
            scalars,
            private_functions,
            public_functions,
            solve_doc: comment_text(&solve.doc),
            solve_body: printer.function_body(&solve.body, true)?,
            layout: LayoutC {
                x: array(l.x),
                du: array(l.du),
                nu: array(l.nu),
                nu_terminal: l.nu_terminal.map(array),
                slack: l.slack.map(array),
                slack_width,
                status_primal: scalar(l.status_primal),
                status_dual: scalar(l.status_dual),
                status_start: scalar(l.status_start),
                status_capped: scalar(l.status_capped),
                status_finite: scalar(l.status_finite),
                status_iterations: scalar(l.status_iterations),
            },
            target,
        })
    }
}

/// The body of `params_from_values` (`from`) or `params_to_values`: every
/// field element in declaration order, last index fastest.
fn params_copy(p: &Program, from: bool) -> String {
    let mut out = String::from("    int n = 0;\n");
    for par in &p.params {
        let dims = param_dims(&par.shape);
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

/// A fully braced initializer of the params struct (`-Wmissing-braces`).
fn default_initializer(p: &Program, defaults: &ParamValues) -> Result<String, Error> {
    if defaults.len() != p.params.len() {
        return Err(internal(format!(
            "{} default parameter values for {} fields",
            defaults.len(),
            p.params.len()
        )));
    }
    let mut fields = Vec::new();
    for (par, values) in p.params.iter().zip(defaults) {
        let dims = param_dims(&par.shape);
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
                .map(|c| braced(c, &dims[1..]))
                .collect::<Result<Vec<_>, _>>()?;
            fields.push(format!(
                "    {{ /* {name} */
        {}
    }},",
                rows.join(",\n        ")
            ));
        } else {
            fields.push(format!("    {}, /* {name} */", braced(values, &dims)?));
        }
    }
    Ok(format!("{{\n{}\n}}", fields.join("\n")))
}

fn braced(values: &[f64], dims: &[usize]) -> Result<String, Error> {
    match dims.split_first() {
        None => c_double(values[0]),
        Some((_, rest)) => {
            let inner: usize = rest.iter().product();
            let parts = values
                .chunks(inner)
                .map(|c| braced(c, rest))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(format!("{{{}}}", parts.join(", ")))
        }
    }
}

// ---- kernel bodies ----------------------------------------------------------

struct Printer<'a> {
    p: &'a Program,
    prefix: &'a str,
}

/// State of printing one function body.
struct Body<'a> {
    p: &'a Program,
    prefix: &'a str,
    out: String,
    /// Temporaries declared at the top of the function (used outside the
    /// scope that defines them, or defined more than once).
    hoisted: HashSet<TempId>,
    /// Counter for the names of `Repeat` loop counters.
    repeats: usize,
}

impl Printer<'_> {
    /// A function body at one level of indentation. `solve` bodies may use
    /// the caller's `iterations`.
    fn function_body(&self, body: &[Stmt], solve: bool) -> Result<String, Error> {
        check_breaks(body, false, false)?;
        if !solve && uses_iterations(body) {
            return Err(internal(
                "only the solve function may run the caller's iteration count".into(),
            ));
        }
        let mut b = Body {
            p: self.p,
            prefix: self.prefix,
            out: String::new(),
            hoisted: hoisted_temps(body),
            repeats: 0,
        };
        let mut hoisted: Vec<TempId> = b.hoisted.iter().copied().collect();
        hoisted.sort_unstable();
        for t in hoisted {
            b.line(1, &format!("double t{t} = 0.0;"));
        }
        let (reads_params, reads_ws) = reads(body);
        if !reads_params {
            b.line(1, "(void)p;");
        }
        if !reads_ws {
            b.line(1, "(void)ws;");
        }
        b.stmts(body, 1)?;
        Ok(b.out)
    }
}

impl Body<'_> {
    fn line(&mut self, level: usize, text: &str) {
        for _ in 0..level {
            self.out.push_str("    ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn stmts(&mut self, body: &[Stmt], level: usize) -> Result<(), Error> {
        for s in body {
            self.stmt(s, level)?;
        }
        Ok(())
    }

    fn atom(&self, a: Atom) -> Result<String, Error> {
        match a {
            Atom::Num(x) => c_double(x),
            Atom::Temp(t) => Ok(format!("t{t}")),
        }
    }

    fn stage(&self, s: StageIndex) -> String {
        match s {
            StageIndex::Fixed(k) => k.to_string(),
            StageIndex::Loop { var, offset } => match offset {
                0 => format!("k{}", var.0),
                o if o > 0 => format!("k{} + {o}", var.0),
                o => format!("k{} - {}", var.0, o.unsigned_abs()),
            },
        }
    }

    fn place(&self, pl: &Place) -> String {
        format!(
            "ws->{}[{}][{}]",
            c_name(&self.p.arrays[pl.array.0].name),
            self.stage(pl.stage),
            pl.col
        )
    }

    fn param(&self, pp: &ParamPlace) -> Result<String, Error> {
        let par = &self.p.params[pp.param.0];
        let name = c_name(&par.name);
        Ok(match &par.shape {
            ParamShape::Scalar => format!("p->{name}"),
            ParamShape::Vector(_) => format!("p->{name}[{}]", pp.col),
            ParamShape::Staged { dims, .. } => {
                let stage = pp
                    .stage
                    .ok_or_else(|| internal(format!("staged `{name}` read without a stage")))?;
                let mut text = format!("p->{name}[{}]", self.stage(stage));
                let mut rest = pp.col;
                for i in 0..dims.len() {
                    let inner: usize = dims[i + 1..].iter().product();
                    let _ = write!(text, "[{}]", rest / inner);
                    rest %= inner;
                }
                text
            }
        })
    }

    fn op(&self, op: &Op) -> Result<String, Error> {
        let a = |x: &Atom| self.atom(*x);
        Ok(match op {
            Op::Add(x, y) => format!("{} + {}", a(x)?, a(y)?),
            Op::Sub(x, y) => format!("{} - {}", a(x)?, a(y)?),
            Op::Mul(x, y) => format!("{} * {}", a(x)?, a(y)?),
            Op::Div(x, y) => format!("{} / {}", a(x)?, a(y)?),
            Op::Neg(x) => format!("-{}", a(x)?),
            // Exactly the Rust emitter's `if a < b { a } else { b }` (NaN and
            // signed zeros included), not fmin.
            Op::Min(x, y) => {
                let (x, y) = (a(x)?, a(y)?);
                format!("{x} < {y} ? {x} : {y}")
            }
            Op::Max(x, y) => {
                let (x, y) = (a(x)?, a(y)?);
                format!("{x} > {y} ? {x} : {y}")
            }
            Op::Sqrt(x) => format!("sqrt({})", a(x)?),
            Op::Load(pl) => self.place(pl),
            Op::LoadParam(pp) => self.param(pp)?,
            Op::LoadScalar(s) => format!("ws->{}", c_name(&self.p.scalars[s.0].name)),
        })
    }

    fn cond(&self, c: &Cond) -> Result<String, Error> {
        Ok(match c {
            Cond::Lt(a, b) => format!("{} < {}", self.atom(*a)?, self.atom(*b)?),
            Cond::Le(a, b) => format!("{} <= {}", self.atom(*a)?, self.atom(*b)?),
            Cond::Gt(a, b) => format!("{} > {}", self.atom(*a)?, self.atom(*b)?),
        })
    }

    fn stmt(&mut self, s: &Stmt, level: usize) -> Result<(), Error> {
        match s {
            Stmt::Comment(c) => self.line(level, &format!("/* {} */", comment_text(c))),
            Stmt::Let(t, op) => {
                let e = self.op(op)?;
                if self.hoisted.contains(t) {
                    self.line(level, &format!("t{t} = {e};"));
                } else {
                    self.line(level, &format!("const double t{t} = {e};"));
                }
            }
            Stmt::Store(pl, a) => {
                let text = format!("{} = {};", self.place(pl), self.atom(*a)?);
                self.line(level, &text);
            }
            Stmt::SetScalar(sc, a) => {
                let text = format!(
                    "ws->{} = {};",
                    c_name(&self.p.scalars[sc.0].name),
                    self.atom(*a)?
                );
                self.line(level, &text);
            }
            Stmt::For {
                var,
                start,
                end,
                reverse,
                body,
            } => {
                let k = format!("k{}", var.0);
                let head = if *reverse {
                    format!("for (int {k} = {}; {k} >= {start}; --{k}) {{", end - 1)
                } else {
                    format!("for (int {k} = {start}; {k} < {end}; ++{k}) {{")
                };
                self.line(level, &head);
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
            Stmt::Repeat { count, body } => {
                let n = format!("n{}", self.repeats);
                self.repeats += 1;
                let bound = match count {
                    Count::Fixed(c) => format!("{c}u"),
                    Count::Iterations { max } => {
                        format!("(iterations < {max}u ? iterations : {max}u)")
                    }
                };
                self.line(
                    level,
                    &format!("for (unsigned int {n} = 0u; {n} < {bound}; ++{n}) {{"),
                );
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let c = self.cond(cond)?;
                self.line(level, &format!("if ({c}) {{"));
                self.stmts(then, level + 1)?;
                if !otherwise.is_empty() {
                    self.line(level, "} else {");
                    self.stmts(otherwise, level + 1)?;
                }
                self.line(level, "}");
            }
            Stmt::Break => self.line(level, "break;"),
            Stmt::Call(f) => {
                let name = &self.p.function(*f).name;
                let text = format!("{}_{name}(ws, p);", self.prefix);
                self.line(level, &text);
            }
            Stmt::Block { comment, body } => {
                self.line(level, &format!("/* {} */", comment_text(comment)));
                self.line(level, "{");
                self.stmts(body, level + 1)?;
                self.line(level, "}");
            }
        }
        Ok(())
    }
}

/// `break` leaves the innermost loop in C as in Rust; the description means
/// the innermost `Repeat`, so a `Break` inside a stage loop would differ.
fn check_breaks(body: &[Stmt], in_repeat: bool, in_for: bool) -> Result<(), Error> {
    for s in body {
        match s {
            Stmt::Break if !in_repeat || in_for => {
                return Err(internal(
                    "a Break outside a Repeat or inside a stage loop".into(),
                ));
            }
            Stmt::Repeat { body, .. } => check_breaks(body, true, false)?,
            Stmt::For { body, .. } => check_breaks(body, in_repeat, true)?,
            Stmt::Block { body, .. } => check_breaks(body, in_repeat, in_for)?,
            Stmt::If {
                then, otherwise, ..
            } => {
                check_breaks(then, in_repeat, in_for)?;
                check_breaks(otherwise, in_repeat, in_for)?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn uses_iterations(body: &[Stmt]) -> bool {
    body.iter().any(|s| match s {
        Stmt::Repeat { count, body } => {
            matches!(count, Count::Iterations { .. }) || uses_iterations(body)
        }
        Stmt::For { body, .. } | Stmt::Block { body, .. } => uses_iterations(body),
        Stmt::If {
            then, otherwise, ..
        } => uses_iterations(then) || uses_iterations(otherwise),
        _ => false,
    })
}

/// Whether a body reads the params and whether it touches the workspace.
fn reads(body: &[Stmt]) -> (bool, bool) {
    let (mut params, mut ws) = (false, false);
    walk(body, &mut |s| match s {
        Stmt::Let(_, Op::LoadParam(_)) => params = true,
        Stmt::Let(_, Op::Load(_) | Op::LoadScalar(_)) | Stmt::Store(..) | Stmt::SetScalar(..) => {
            ws = true
        }
        Stmt::Call(_) => {
            params = true;
            ws = true;
        }
        _ => {}
    });
    (params, ws)
}

/// Temporaries that C block scoping cannot hold as `const` locals where they
/// are defined: read where no enclosing scope has defined them yet, or
/// defined more than once. The interpreter's temporaries live for the whole
/// function, so declaring these at the top keeps its meaning.
fn hoisted_temps(body: &[Stmt]) -> HashSet<TempId> {
    struct Scopes {
        open: Vec<HashSet<TempId>>,
        defined: HashMap<TempId, usize>,
        hoisted: HashSet<TempId>,
    }
    impl Scopes {
        fn walk(&mut self, body: &[Stmt]) {
            self.open.push(HashSet::new());
            for s in body {
                let mut read = HashSet::new();
                uses(s, &mut read);
                for t in read {
                    if !self.open.iter().any(|scope| scope.contains(&t)) {
                        self.hoisted.insert(t);
                    }
                }
                match s {
                    Stmt::Let(t, _) => {
                        *self.defined.entry(*t).or_default() += 1;
                        self.open.last_mut().expect("a scope").insert(*t);
                    }
                    Stmt::For { body, .. }
                    | Stmt::Repeat { body, .. }
                    | Stmt::Block { body, .. } => self.walk(body),
                    Stmt::If {
                        then, otherwise, ..
                    } => {
                        self.walk(then);
                        self.walk(otherwise);
                    }
                    _ => {}
                }
            }
            self.open.pop();
        }
    }
    let mut scopes = Scopes {
        open: Vec::new(),
        defined: HashMap::new(),
        hoisted: HashSet::new(),
    };
    scopes.walk(body);
    let mut hoisted = scopes.hoisted;
    hoisted.extend(
        scopes
            .defined
            .iter()
            .filter(|&(_, &n)| n > 1)
            .map(|(&t, _)| t),
    );
    hoisted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_print_so_they_read_back_exactly() {
        for x in [
            1.0,
            -2.0,
            0.05,
            0.1 + 0.2,
            2.220446049250313e-16,
            -1.7976931348623157e308,
            5e-324,
            1e21,
            -0.0,
        ] {
            let text = c_double(x).unwrap();
            let inner = text.trim_start_matches("(-").trim_end_matches(')');
            let back: f64 = inner.parse().unwrap();
            let back = if text.starts_with("(-") { -back } else { back };
            assert_eq!(back.to_bits(), x.to_bits(), "{x:?} printed as {text}");
            assert!(
                inner.contains('.') || inner.contains('e'),
                "{text} would be an integer constant in C"
            );
        }
        assert_eq!(c_double(1.0).unwrap(), "1.0");
        assert_eq!(c_double(-2.5).unwrap(), "(-2.5)");
        assert_eq!(c_double(f64::NEG_INFINITY).unwrap(), "(-HUGE_VAL)");
        assert!(c_double(f64::NAN).is_err());
    }

    #[test]
    fn a_temp_read_outside_its_scope_is_hoisted() {
        let inner = Stmt::Block {
            comment: "inner".into(),
            body: vec![Stmt::Let(1, Op::Add(Atom::Num(1.0), Atom::Num(2.0)))],
        };
        let read = Stmt::Let(2, Op::Neg(Atom::Temp(1)));
        let local = Stmt::Let(3, Op::Neg(Atom::Temp(2)));
        let hoisted = hoisted_temps(&[inner, read, local]);
        assert_eq!(hoisted, HashSet::from([1]));
    }

    #[test]
    fn keywords_cannot_prefix_symbols() {
        assert!(check_identifier("double").is_err());
        assert!(check_identifier("9lives").is_err());
        assert!(check_identifier("ardrone_axis").is_ok());
        assert_eq!(c_name("for"), "for_");
    }
}
