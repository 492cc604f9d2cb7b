//! The public skeleton of the Rust module, rendered from the generated API
//! ([`api::Api`], [`api::constants`]): the constants, `Params`, `Status`,
//! `StatusCode`, `Solver::status` and `target_state`. What they hold is described in `emit/api.rs`; this
//! module only spells it in Rust.

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use super::{num, real_type, usize_lit};
use crate::describe::ir::{Program, ScalarId};
use crate::emit::api::{self, Api, StatusValue};
use crate::spec::problem::{Precision, StatusCode};

/// `/// doc` and `pub const NAME: type = value;` of one API constant.
pub(super) fn constant(c: &api::Constant, precision: Precision) -> TokenStream {
    let id = format_ident!("{}", c.name);
    let doc = format!(" {}", c.rust_doc.unwrap_or_default());
    let (ty, value) = match c.value {
        api::Value::Count(n) | api::Value::Large(n) => (quote!(usize), {
            let n = usize_lit(n);
            quote!(#n)
        }),
        api::Value::Real(x) => (real_type(precision), num(x, precision)),
    };
    quote!(#[doc = #doc] pub const #id: #ty = #value;)
}

/// One `#[doc]` a line of `doc` (`\n` separates them).
fn doc_lines(doc: &str) -> TokenStream {
    let lines = doc.lines().map(|l| format!(" {l}"));
    quote!(#(#[doc = #lines])*)
}

/// `Params`, the constants that count its fields (`param_consts`),
/// `BOUND_NAMES` and `Params`' functions.
pub(super) fn params(api: &Api, param_consts: TokenStream, precision: Precision) -> TokenStream {
    let real = real_type(precision);
    let fields = api.params.iter().map(|f| {
        let id = format_ident!("{}", f.name);
        let doc = format!(" {}.", f.doc);
        let ty = f.dims.iter().rev().fold(real.clone(), |ty, d| {
            let d = usize_lit(*d);
            quote!([#ty; #d])
        });
        quote!(#[doc = #doc] pub #id: #ty,)
    });
    let zero = api.params.iter().map(|f| {
        let id = format_ident!("{}", f.name);
        let z = f.dims.iter().rev().fold(quote!(0.0), |z, d| {
            let d = usize_lit(*d);
            quote!([#z; #d])
        });
        quote!(#id: #z,)
    });
    let bounds: Vec<_> = api.params.iter().filter(|f| f.bound).collect();
    let bound_names = bounds.iter().map(|f| Literal::string(&f.name));
    let bound_refs = bounds.iter().map(|f| {
        let id = format_ident!("{}", f.name);
        quote!(&mut self.#id)
    });
    quote! {
        /// What arrives at run time for one solve.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params { #(#fields)* }

        #param_consts
        /// Names of the run-time bound fields, in the order of `Params::bounds_mut`.
        pub const BOUND_NAMES: [&str; N_BOUNDS] = [#(#bound_names),*];

        impl Params {
            /// All zeros.
            pub const fn zeroed() -> Self { Params { #(#zero)* } }

            /// The run-time bound fields in `BOUND_NAMES` order, for generic code.
            pub fn bounds_mut(&mut self) -> [&mut #real; N_BOUNDS] { [#(#bound_refs),*] }
        }

        impl Default for Params {
            fn default() -> Self { Self::zeroed() }
        }
    }
}

/// `Status`, `StatusCode` and their functions.
pub(super) fn status(api: &Api, precision: Precision) -> TokenStream {
    let real = real_type(precision);
    let fields = api.status.iter().map(|f| {
        let id = format_ident!("{}", f.name);
        let doc = doc_lines(f.rust_doc);
        let ty = match f.value {
            StatusValue::Count(_) => quote!(u32),
            StatusValue::Real(_) | StatusValue::Constant(_) => real.clone(),
            StatusValue::Flag(_) => quote!(bool),
            StatusValue::Code(_) => quote!(StatusCode),
        };
        quote!(#doc pub #id: #ty,)
    });
    let variants = StatusCode::ALL.iter().map(|c| {
        let id = format_ident!("{}", c.rust_name());
        let doc = format!(" {}", c.doc());
        let v = Literal::u8_unsuffixed(*c as u8);
        quote!(#[doc = #doc] #id = #v,)
    });
    // Compared as numbers: `v as u8` would map NaN (and 0.5) to `Ok`.
    let arms = StatusCode::ALL.iter().map(|c| {
        let id = format_ident!("{}", c.rust_name());
        let v = Literal::f64_unsuffixed(f64::from(*c as u8));
        quote!(if v == #v { return StatusCode::#id; })
    });
    let usable = api
        .usable_codes
        .iter()
        .map(|c| format_ident!("{}", c.rust_name()));
    quote! {
        /// How a solve went.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Status { #(#fields)* }

        /// How a solve ended: the most serious that applies.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr(u8)]
        pub enum StatusCode { #(#variants)* }

        impl StatusCode {
            /// The code the workspace stores as a number; any other value
            /// (NaN included) is `NotFinite`.
            fn from_value(v: #real) -> StatusCode {
                #(#arms)*
                StatusCode::NotFinite
            }
        }

        impl Status {
            /// The first input may be applied: `Ok`, or `PrimalResidual`
            /// (a fixed-iteration solve not converged yet, still its best move).
            pub fn is_good(&self) -> bool {
                matches!(self.code, #(StatusCode::#usable)|*)
            }

            /// `Ok` and the dual residual within `PRIMAL_TOLERANCE` too:
            /// the barrier problem's solution, within `GAP_BOUND` of the
            /// QP's optimum (what a fixed-iteration solve need not reach).
            pub fn converged(&self) -> bool {
                self.code == StatusCode::Ok && self.dual_residual <= PRIMAL_TOLERANCE
            }
        }
    }
}

/// `Solver::status`: each status field read from the workspace.
pub(super) fn status_fn(api: &Api, p: &Program) -> TokenStream {
    let scalar = |s: ScalarId| format_ident!("{}", p.scalars[s.0].name);
    let fields = api.status.iter().map(|f| {
        let id = format_ident!("{}", f.name);
        let value = match f.value {
            StatusValue::Count(s) => {
                let s = scalar(s);
                quote!(self.#s as u32)
            }
            StatusValue::Real(s) => {
                let s = scalar(s);
                quote!(self.#s)
            }
            StatusValue::Flag(s) => {
                let s = scalar(s);
                quote!(self.#s > 0.5)
            }
            StatusValue::Code(s) => {
                let s = scalar(s);
                quote!(StatusCode::from_value(self.#s))
            }
            StatusValue::Constant(name) => {
                let c = format_ident!("{}", name);
                quote!(#c)
            }
        };
        quote!(#id: #value,)
    });
    quote! {
        /// The status of the last solve.
        pub fn status(&self) -> Status {
            Status { #(#fields)* }
        }
    }
}

/// The free function `target_state` (eq. 10).
pub(super) fn target_state(api: &Api, precision: Precision) -> TokenStream {
    let real = real_type(precision);
    let t = &api.target_state;
    let matrix = format_ident!("{}", t.matrix);
    let arguments = t.arguments.iter().map(|(name, len)| {
        let (name, len) = (format_ident!("{}", name), format_ident!("{}", len));
        quote!(#name: &[#real; #len])
    });
    let sums = t.terms.iter().map(|term| {
        let (arg, len) = (
            format_ident!("{}", term.argument),
            format_ident!("{}", term.len),
        );
        let col = match term.offset {
            Some(o) => {
                let o = format_ident!("{}", o);
                quote!(#o + j)
            }
            None => quote!(j),
        };
        quote!(for j in 0..#len { acc += #matrix[i][#col] * #arg[j]; })
    });
    quote! {
        /// Target state for a position setpoint and disturbance estimate
        /// (eq. 10): the least-squares solution of `[I - A; C] xS = (w, rS)`.
        pub fn target_state(#(#arguments),*) -> [#real; NX] {
            let mut xs = [0.0; NX];
            for (i, x) in xs.iter_mut().enumerate() {
                let mut acc = 0.0;
                #(#sums)*
                *x = acc;
            }
            xs
        }
    }
}

/// The solution's accessors of `Solver` ([`api::Accessor`]).
pub(super) fn accessors(api: &Api, p: &Program) -> TokenStream {
    let real = real_type(p.precision);
    let fns = api.accessors.iter().map(|a| {
        let name = format_ident!("{}", a.name);
        let doc = format!(" {}", a.rust_doc);
        let width = format_ident!("{}", a.width);
        let array = a.array.map(|id| format_ident!("{}", p.arrays[id.0].name));
        let first = usize_lit(a.first_stage);
        let stage = match a.first_stage {
            0 => quote!(k),
            _ => quote!(k + #first),
        };
        let stages = match a.stages {
            api::Stages::One => None,
            api::Stages::Horizon => Some(quote!(HORIZON)),
            api::Stages::HorizonAndFinal => Some(quote!(HORIZON + 1)),
        };
        let (ty, body) = match (&stages, &array) {
            (None, Some(arr)) => (quote!([#real; #width]), quote!(self.#arr[#first])),
            (None, None) => (quote!([#real; #width]), quote!([0.0; #width])),
            (Some(s), Some(arr)) => (
                quote!([[#real; #width]; #s]),
                quote! {
                    let mut out = [[0.0; #width]; #s];
                    for (k, o) in out.iter_mut().enumerate() { *o = self.#arr[#stage]; }
                    out
                },
            ),
            (Some(s), None) => (quote!([[#real; #width]; #s]), quote!([[0.0; #width]; #s])),
        };
        quote! {
            #[doc = #doc]
            pub fn #name(&self) -> #ty { #body }
        }
    });
    quote!(#(#fns)*)
}
