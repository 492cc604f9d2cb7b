//! The Rust emitter: the solver description as one `no_std` module, built
//! with `quote`, checked by `syn` and formatted by `prettyplease`.
//!
//! Comments of the description are carried through `prettyplease` as
//! `__fastmpc_comment!("...")` statements and turned into `//` lines after
//! formatting (it keeps only doc comments).

use std::cell::RefCell;
use std::collections::HashMap;

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

mod skeleton;

use super::api::{self, Api};
use crate::describe::ir::*;
use crate::error::Error;
use crate::spec::problem::Precision;

/// Source of the module `pub mod <name> { ... }` for `program` (refused
/// unless [`Program::validate`] accepts it).
pub fn emit_module(program: &Program, source: &str) -> Result<String, Error> {
    program.validate()?;
    let comments = RefCell::new(Vec::new());
    let tokens = module_tokens(program, source, &comments);
    let file: syn::File = syn::parse2(tokens)
        .map_err(|e| Error::Internal(format!("the emitted Rust does not parse: {e}")))?;
    let text = prettyplease::unparse(&file);
    Ok(restore_comments(&text, &comments.borrow()))
}

/// Replace each `__fastmpc_comment!(N);` line by `// <comment N>`.
fn restore_comments(text: &str, comments: &[String]) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let trimmed = line.trim_start();
        let index = trimmed
            .strip_prefix("__fastmpc_comment!(")
            .and_then(|r| r.strip_suffix(");"))
            .and_then(|n| n.parse::<usize>().ok());
        if let Some(i) = index {
            let indent = &line[..line.len() - trimmed.len()];
            out.push_str(indent);
            out.push_str("// ");
            out.push_str(&comments[i]);
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
}

/// The Rust type of the solver's reals.
fn real_type(precision: Precision) -> TokenStream {
    match precision {
        Precision::F64 => quote!(f64),
        Precision::F32 => quote!(f32),
    }
}

/// A literal of the solver's type: `x` rounded once to it (a spec constant
/// is computed in f64 and rounded when printed).
fn num(x: f64, precision: Precision) -> TokenStream {
    let rounded = precision.round(x);
    if rounded.is_infinite() {
        let ty = real_type(precision);
        return if rounded < 0.0 {
            quote!(-#ty::INFINITY)
        } else {
            quote!(#ty::INFINITY)
        };
    }
    let lit = match precision {
        Precision::F64 => Literal::f64_suffixed(x.abs()),
        Precision::F32 => Literal::f32_suffixed((x as f32).abs()),
    };
    // Unary minus binds tighter than any binary operator the emitter prints.
    if x.is_sign_negative() {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

fn usize_lit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

/// An IR name or index expression ([`LoopId::name`], [`Col::expr`], ...)
/// as tokens: the text is shared with the C printer.
fn tokens(text: String) -> TokenStream {
    text.parse()
        .expect("IR names and index expressions are valid Rust")
}

/// A loop's end; an end with an offset in parentheses, as the range's
/// operand.
fn bound(b: Bound) -> TokenStream {
    let e = tokens(b.expr());
    match b {
        Bound::Var { offset, .. } if offset > 0 => quote!((#e)),
        _ => e,
    }
}

struct Ctx<'a> {
    p: &'a Program,
    comments: &'a RefCell<Vec<String>>,
    /// Registers of the function being emitted.
    regs: RefCell<HashMap<TempId, usize>>,
    /// Its temporaries declared where they are defined.
    inline: RefCell<std::collections::HashSet<TempId>>,
}

impl Ctx<'_> {
    fn comment(&self, text: &str) -> TokenStream {
        let mut c = self.comments.borrow_mut();
        c.push(text.to_string());
        let i = usize_lit(c.len() - 1);
        quote!(__fastmpc_comment!(#i);)
    }

    fn temp(&self, t: TempId) -> Ident {
        format_ident!("r{}", self.regs.borrow()[&t])
    }

    /// A function body with its register declarations.
    fn function_body(&self, body: &[Stmt]) -> TokenStream {
        let regs = super::regs::allocate(body);
        let inline_regs: std::collections::HashSet<usize> =
            regs.inline.iter().map(|t| regs.of[t]).collect();
        *self.regs.borrow_mut() = regs.of;
        *self.inline.borrow_mut() = regs.inline;
        let decls = (0..regs.count)
            .filter(|i| !inline_regs.contains(i))
            .map(|i| {
                let r = format_ident!("r{}", i);
                let real = real_type(self.p.precision);
                if regs.reassigned[i] {
                    quote!(let mut #r: #real;)
                } else {
                    quote!(let #r: #real;)
                }
            });
        let b = self.body(body);
        quote!(#(#decls)* #b)
    }

    fn atom(&self, a: Atom) -> TokenStream {
        match a {
            Atom::Num(x) => num(x, self.p.precision),
            Atom::Temp(t) => {
                let i = self.temp(t);
                quote!(#i)
            }
        }
    }

    /// `a`, or `-a` (exact) when `negate`.
    fn signed(&self, a: Atom, negate: bool) -> TokenStream {
        match (a, negate) {
            (_, false) => self.atom(a),
            (Atom::Num(x), true) => self.atom(Atom::Num(-x)),
            (Atom::Temp(t), true) => {
                let i = self.temp(t);
                quote!(-#i)
            }
        }
    }

    /// libm's fused multiply-add of the precision (one rounding; core has
    /// none in no_std).
    fn fma(&self) -> TokenStream {
        match self.p.precision {
            Precision::F64 => quote!(libm::fma),
            Precision::F32 => quote!(libm::fmaf),
        }
    }

    fn stage(&self, s: StageIndex) -> TokenStream {
        match s {
            StageIndex::Fixed(k) => {
                let l = usize_lit(k);
                quote!(#l)
            }
            StageIndex::Loop { offset, .. } => {
                let o = usize_lit(offset.unsigned_abs());
                match offset {
                    0 => quote!(k),
                    o2 if o2 > 0 => quote!(k + #o),
                    _ => quote!(k - #o),
                }
            }
        }
    }

    fn place(&self, pl: &Place) -> TokenStream {
        let arr = format_ident!("{}", self.p.arrays[pl.array.0].name);
        let st = self.stage(pl.stage);
        let col = tokens(pl.col.expr());
        quote!(self.#arr[#st][#col])
    }

    fn param(&self, pp: &ParamPlace) -> TokenStream {
        let par = &self.p.params[pp.param.0];
        let name = format_ident!("{}", par.name);
        match &par.shape {
            ParamShape::Scalar => quote!(p.#name),
            ParamShape::Vector(_) => {
                let c = usize_lit(pp.col);
                quote!(p.#name[#c])
            }
            ParamShape::Staged { dims, .. } => {
                let st = self.stage(pp.stage.expect("staged parameter has a stage"));
                let mut rest = pp.col;
                let mut idx = Vec::new();
                for (i, _) in dims.iter().enumerate() {
                    let inner: usize = dims[i + 1..].iter().product();
                    idx.push(usize_lit(rest / inner));
                    rest %= inner;
                }
                quote!(p.#name[#st] #([#idx])*)
            }
        }
    }

    fn scalar(&self, s: ScalarId) -> Ident {
        format_ident!("{}", self.p.scalars[s.0].name)
    }

    fn op(&self, op: &Op) -> TokenStream {
        let a = |x: &Atom| self.atom(*x);
        match op {
            Op::Add(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(#x + #y)
            }
            Op::Sub(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(#x - #y)
            }
            Op::Mul(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(#x * #y)
            }
            Op::Div(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(#x / #y)
            }
            Op::Neg(x) => {
                let x = a(x);
                quote!(-#x)
            }
            Op::Min(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(if #x < #y { #x } else { #y })
            }
            Op::Max(x, y) => {
                let (x, y) = (a(x), a(y));
                quote!(if #x > #y { #x } else { #y })
            }
            Op::Sqrt(x) => {
                let x = a(x);
                match self.p.precision {
                    Precision::F64 => quote!(libm::sqrt(#x)),
                    Precision::F32 => quote!(libm::sqrtf(#x)),
                }
            }
            Op::MulAdd {
                a: x,
                b: y,
                c: z,
                negate_product,
                negate_addend,
            } => {
                let (x, y) = (self.signed(*x, *negate_product), a(y));
                let (z, fma) = (self.signed(*z, *negate_addend), self.fma());
                quote!(#fma(#x, #y, #z))
            }
            Op::Load(pl) => self.place(pl),
            Op::LoadParam(pp) => self.param(pp),
            Op::LoadScalar(s) => {
                let s = self.scalar(*s);
                quote!(self.#s)
            }
            Op::LoadAcc(acc) => {
                let a = format_ident!("{}", acc.name());
                quote!(#a)
            }
            Op::LoadConst { matrix, row, col } => {
                let m = format_ident!("{}", self.p.consts[matrix.0].name);
                let (r, c) = (tokens(row.expr()), tokens(col.expr()));
                quote!(#m[#r][#c])
            }
        }
    }

    fn body(&self, body: &[Stmt]) -> TokenStream {
        let stmts = body.iter().map(|s| self.stmt(s));
        quote!(#(#stmts)*)
    }

    fn stmt(&self, s: &Stmt) -> TokenStream {
        match s {
            Stmt::Comment(c) => self.comment(c),
            Stmt::Let(t, op) => {
                let dest = self.regs.borrow()[t];
                let reg = |a: &Atom| match a {
                    Atom::Temp(x) => Some(self.regs.borrow()[x]),
                    Atom::Num(_) => None,
                };
                let declare = self.inline.borrow().contains(t);
                let t = self.temp(*t);
                if declare {
                    let e = self.op(op);
                    return quote!(let #t = #e;);
                }
                // `r = r + b` as `r += b` (+ and * commute exactly in IEEE arithmetic)
                let compound = match op {
                    Op::Add(a, b) if reg(a) == Some(dest) => Some((quote!(+=), *b)),
                    Op::Add(a, b) if reg(b) == Some(dest) => Some((quote!(+=), *a)),
                    Op::Mul(a, b) if reg(a) == Some(dest) => Some((quote!(*=), *b)),
                    Op::Mul(a, b) if reg(b) == Some(dest) => Some((quote!(*=), *a)),
                    Op::Sub(a, b) if reg(a) == Some(dest) => Some((quote!(-=), *b)),
                    Op::Div(a, b) if reg(a) == Some(dest) => Some((quote!(/=), *b)),
                    _ => None,
                };
                match compound {
                    Some((o, rhs)) => {
                        let rhs = self.atom(rhs);
                        quote!(#t #o #rhs;)
                    }
                    None => {
                        let e = self.op(op);
                        quote!(#t = #e;)
                    }
                }
            }
            Stmt::Store(pl, a) => {
                let pl = self.place(pl);
                let a = self.atom(*a);
                quote!(#pl = #a;)
            }
            Stmt::SetScalar(sc, a) => {
                let sc = self.scalar(*sc);
                let a = self.atom(*a);
                quote!(self.#sc = #a;)
            }
            Stmt::Acc(acc, a) => {
                let (v, a) = (format_ident!("{}", acc.name()), self.atom(*a));
                let real = real_type(self.p.precision);
                quote!(let mut #v: #real = #a;)
            }
            Stmt::Accumulate {
                acc,
                sub,
                value,
                times: None,
            } => {
                let (v, x) = (format_ident!("{}", acc.name()), self.atom(*value));
                if *sub {
                    quote!(#v -= #x;)
                } else {
                    quote!(#v += #x;)
                }
            }
            Stmt::Accumulate {
                acc,
                sub,
                value,
                times: Some(times),
            } => {
                let v = format_ident!("{}", acc.name());
                let (x, y, fma) = (self.signed(*value, *sub), self.atom(*times), self.fma());
                quote!(#v = #fma(#x, #y, #v);)
            }
            Stmt::For {
                start,
                end,
                reverse,
                body,
                ..
            } => {
                let (s, e) = (usize_lit(*start), usize_lit(*end));
                let b = self.body(body);
                if *reverse {
                    quote!(for k in (#s..#e).rev() { #b })
                } else {
                    quote!(for k in #s..#e { #b })
                }
            }
            Stmt::Loop {
                var,
                start,
                end,
                reverse,
                body,
            } => {
                let i = format_ident!("{}", var.name());
                let (s, e) = (bound(*start), bound(*end));
                let b = self.body(body);
                if *reverse {
                    quote!(for #i in (#s..#e).rev() { #b })
                } else {
                    quote!(for #i in #s..#e { #b })
                }
            }
            Stmt::Repeat { count, body } => {
                let b = self.body(body);
                match count {
                    Count::Fixed(n) => {
                        let n = usize_lit(*n);
                        quote!(for _ in 0..#n { #b })
                    }
                    Count::Iterations { .. } => {
                        quote!(for _ in 0..iterations.min(MAX_ITERATIONS) { #b })
                    }
                }
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let c = match cond {
                    Cond::Lt(a, b) => {
                        let (a, b) = (self.atom(*a), self.atom(*b));
                        quote!(#a < #b)
                    }
                    Cond::Le(a, b) => {
                        let (a, b) = (self.atom(*a), self.atom(*b));
                        quote!(#a <= #b)
                    }
                    Cond::Gt(a, b) => {
                        let (a, b) = (self.atom(*a), self.atom(*b));
                        quote!(#a > #b)
                    }
                };
                let t = self.body(then);
                if otherwise.is_empty() {
                    quote!(if #c { #t })
                } else {
                    let o = self.body(otherwise);
                    quote!(if #c { #t } else { #o })
                }
            }
            Stmt::Break => quote!(break;),
            Stmt::Call(f) => {
                let name = format_ident!("{}", self.p.function(*f).name);
                quote!(self.#name(p);)
            }
            Stmt::Block { comment: c, body } => {
                let c = self.comment(c);
                let b = self.body(body);
                quote!(#c { #b })
            }
        }
    }
}

fn matrix_tokens(rows: &[Vec<f64>], precision: Precision) -> TokenStream {
    let rs = rows.iter().map(|r| {
        let es = r.iter().map(|&x| num(x, precision));
        quote!([#(#es),*])
    });
    quote!([#(#rs),*])
}

fn module_tokens(p: &Program, source: &str, comments: &RefCell<Vec<String>>) -> TokenStream {
    let cx = Ctx {
        p,
        comments,
        regs: RefCell::new(HashMap::new()),
        inline: RefCell::new(std::collections::HashSet::new()),
    };
    let name = format_ident!("{}", p.name);
    let real = real_type(p.precision);
    let (sizes, param_consts): (Vec<_>, Vec<_>) = api::constants(p)
        .into_iter()
        .filter(|c| c.rust_doc.is_some())
        .partition(|c| c.group == api::Group::Sizes);
    let sizes = sizes.iter().map(|c| skeleton::constant(c, p.precision));
    let param_consts = param_consts
        .iter()
        .map(|c| skeleton::constant(c, p.precision));
    let api_of = Api::of(p);
    let params = skeleton::params(&api_of, quote!(#(#param_consts)*), p.precision);
    let status = skeleton::status(&api_of, p.precision);
    let status_fn = skeleton::status_fn(&api_of, p);
    let target_state = skeleton::target_state(&api_of, p.precision);
    let accessors = skeleton::accessors(&api_of, p);
    let module_doc = format!(
        " Fast MPC solver `{}`, generated by fastmpc-codegen from `{}`. Do not edit:\n regenerate instead. The workspace is `Solver`; one MPC step is `Solver::solve`.\n Equation numbers are Greatwood and Richards' (AIAA GNC 2013), as fastmpc's docs/method.md\n cites them; the order of operations is that of fastmpc-codegen's reference\n solver, `fastmpc_codegen::reference`, which this module equals bit for bit.\n The Newton system is solved {}.",
        p.name,
        source,
        p.factorization.summary()
    ) + &match api::runtime_summary(p) {
        s if s.is_empty() => s,
        s => format!("\n {s}"),
    };

    let consts = p.consts.iter().map(|c| {
        let id = format_ident!("{}", c.name);
        let doc = format!(" {}.", c.doc);
        let (r, cols) = (
            usize_lit(c.rows.len()),
            usize_lit(c.rows.first().map_or(0, |x| x.len())),
        );
        let m = matrix_tokens(&c.rows, p.precision);
        quote!(#[doc = #doc] pub const #id: [[#real; #cols]; #r] = #m;)
    });

    // Workspace
    let ws_fields = p.arrays.iter().map(|a| {
        let id = format_ident!("{}", a.name);
        let doc = format!(" {}.", a.doc);
        let (s, w) = (usize_lit(a.stages), usize_lit(a.width));
        quote!(#[doc = #doc] #id: [[#real; #w]; #s],)
    });
    let ws_zero = p.arrays.iter().map(|a| {
        let id = format_ident!("{}", a.name);
        let (s, w) = (usize_lit(a.stages), usize_lit(a.width));
        quote!(#id: [[0.0; #w]; #s],)
    });
    let sc_fields = p.scalars.iter().map(|s| {
        let id = format_ident!("{}", s.name);
        let doc = format!(" {}.", s.doc);
        quote!(#[doc = #doc] #id: #real,)
    });
    let sc_zero = p.scalars.iter().map(|s| {
        let id = format_ident!("{}", s.name);
        quote!(#id: 0.0,)
    });

    let l = &p.layout;
    // The layout's functions in API order, then any other but solve (private
    // ones without `pub`): every function a `Call` may name, as in the C.
    let api_fns = [l.check, l.start, l.iterate, l.finish];
    let others = (0..p.functions.len())
        .map(FunctionId)
        .filter(|f| *f != l.solve && !api_fns.contains(f));
    let fns = api_fns.into_iter().chain(others).map(|f| {
        let fun = p.function(f);
        let id = format_ident!("{}", fun.name);
        let doc = format!(" {}", fun.doc);
        let body = cx.function_body(&fun.body);
        let p_name = if uses_params(&fun.body) {
            format_ident!("p")
        } else {
            format_ident!("_p")
        };
        if fun.public {
            quote!(
                #[doc = #doc]
                #[doc = ""]
                #[doc = " Public for step-by-step use and testing; `solve` runs the whole step."]
                pub fn #id(&mut self, #p_name: &Params) { #body }
            )
        } else {
            quote!(#[doc = #doc] fn #id(&mut self, #p_name: &Params) { #body })
        }
    });
    let solve_body = cx.function_body(&p.function(l.solve).body);
    let s_params_ok = cx.scalar(l.params_ok);
    let soft_rows = l.soft_rows.iter().map(|&n| usize_lit(n));

    // Element loops index several arrays by one variable, as the formulas
    // they print do; only modules that have them carry the allowance.
    let loops_allowed = if has_element_loops(p) {
        quote!(#[allow(clippy::needless_range_loop)])
    } else {
        quote!()
    };

    quote! {
        #[doc = #module_doc]
        #[allow(unused_assignments)]
        #loops_allowed
        pub mod #name {
            #(#sizes)*
            /// Soft rows of each stage 0..=T (the columns of `Solver::slacks` in use).
            pub const SOFT_ROWS: [usize; HORIZON + 1] = [#(#soft_rows),*];
            #(#consts)*

            #params

            #status

            /// The solver's workspace, holding the warm start between solves.
            #[derive(Clone, Debug)]
            pub struct Solver {
                #(#ws_fields)*
                #(#sc_fields)*
            }

            impl Default for Solver {
                fn default() -> Self { Self::new() }
            }

            impl Solver {
                /// A zeroed workspace: the first solve starts cold.
                pub const fn new() -> Self { Solver { #(#ws_zero)* #(#sc_zero)* } }

                /// Forget the warm start.
                pub fn reset(&mut self) { *self = Self::new(); }

                /// One MPC step with `ITERATIONS` Newton iterations.
                #[must_use]
                pub fn solve(&mut self, p: &Params) -> Status { self.solve_with_iterations(p, ITERATIONS) }

                /// One MPC step with `iterations` Newton iterations (at most `MAX_ITERATIONS`).
                #[must_use]
                pub fn solve_with_iterations(&mut self, p: &Params, iterations: usize) -> Status {
                    #solve_body
                    self.status()
                }

                #(#fns)*

                #status_fn

                /// The verdict of the last `check_params` (which `solve` runs
                /// first): whether the parameters were accepted.
                pub fn params_accepted(&self) -> bool { self.#s_params_ok > 0.5 }

                #accessors
            }

            #target_state
        }
    }
}

/// Whether a body reads the parameters (directly, or by passing them on
/// in a call).
fn uses_params(body: &[Stmt]) -> bool {
    let mut uses = false;
    walk(body, &mut |s| match s {
        Stmt::Let(_, Op::LoadParam(_)) | Stmt::Call(_) => uses = true,
        _ => {}
    });
    uses
}

/// Whether any function of `p` has an element loop ([`Stmt::Loop`]).
fn has_element_loops(p: &Program) -> bool {
    let mut found = false;
    for f in &p.functions {
        walk(&f.body, &mut |s| found |= matches!(s, Stmt::Loop { .. }));
    }
    found
}
