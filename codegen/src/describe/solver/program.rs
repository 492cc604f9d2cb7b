//! The program of a description: every phase traced in order into the
//! functions of the generated API (`solve`, `iterate`, `start`, `finish`, ...),
//! and the Newton iteration as one function.

use crate::describe::ir::*;
use crate::describe::trace::{CondKind, Knowledge, Sym, Tracer};
use crate::spec::model::rows_of;
use crate::spec::problem::{Factorization, StatusCode};

use super::Desc;

impl Desc<'_> {
    pub(super) fn build(&mut self) -> Program {
        let start = self.start_fn();
        let iterate = self.iterate_fn();
        let finish = self.finish_fn();
        let check = self.check_fn();
        let mut functions = vec![start, iterate, finish, check];
        let (fs, fi, ff, fc) = (FunctionId(0), FunctionId(1), FunctionId(2), FunctionId(3));
        // solve = check the parameters; start, the Newton iterations, finish
        self.t.call(fc);
        let max = crate::spec::lower::MAX_ITERATIONS;
        let s = &self.s;
        let (ok, code, iterations, primal, dual, start_n, capped, factored, finite) = (
            s.params_ok,
            s.code,
            s.iterations,
            s.primal,
            s.dual,
            s.start,
            s.capped,
            s.status_factored,
            s.finite,
        );
        self.t.if_then(
            |t| (t.load_scalar(ok), CondKind::Gt, Sym::C(0.5)),
            |t| {
                t.call(fs);
                t.repeat(Count::Iterations { max }, |t| t.call(fi));
                t.call(ff);
            },
            |t| {
                t.comment("invalid parameters: nothing computed, the warm start kept");
                for z in [iterations, primal, dual, start_n, capped] {
                    t.set_scalar(z, Sym::ZERO);
                }
                for one in [factored, finite] {
                    t.set_scalar(one, Sym::ONE);
                }
                t.set_scalar(code, Sym::C(StatusCode::InvalidParams as u8 as f64));
            },
        );
        debug_assert_eq!(self.t.first_extra, functions.len() + 1, "after solve");
        functions.push(Function {
            name: "solve".into(),
            doc: "One MPC step: check the parameters, then start (warm or cold), the Newton iterations, the status.".into(),
            body: self.t.take_body(),
            public: true,
        });
        functions.append(&mut self.t.extra_functions);
        let p = self.p;
        let target = rows_of(&crate::instance::target::target_matrix(p));
        Program {
            name: p.name.clone(),
            nx: self.nx,
            nu: self.nu,
            ny: p.ny(),
            horizon: self.horizon,
            n_terminal: self.nf,
            iterations: p.settings.iterations,
            max_iterations: max,
            kappa: p.settings.kappa,
            gap_bound: p.settings.kappa * p.barrier_terms() as f64,
            primal_tolerance: p.settings.primal_tolerance,
            factorization: self.factorization,
            precision: self.options.precision.unwrap_or(p.settings.precision),
            fma: self.options.fma.unwrap_or(p.settings.fma),
            arrays: self.t.arrays.clone(),
            scalars: self.t.scalars.clone(),
            params: self.t.params.clone(),
            functions,
            consts: vec![
                ConstMatrix {
                    name: "A".into(),
                    doc: "discrete A of x(k+1) = A x(k) + B du(k) + w".into(),
                    rows: rows_of(&p.model.a),
                },
                ConstMatrix {
                    name: "B".into(),
                    doc: "discrete B".into(),
                    rows: rows_of(&p.model.b),
                },
                ConstMatrix {
                    name: "C".into(),
                    doc: "output matrix: r(k) = C x(k)".into(),
                    rows: rows_of(&p.model.c),
                },
                ConstMatrix {
                    name: "TARGET_MATRIX".into(),
                    doc: "least-squares solution matrix of eq. 10: xS = M (w, rS)".into(),
                    rows: target,
                },
            ],
            layout: Layout {
                x: self.a.x,
                du: self.a.du,
                nu: self.a.nu,
                nu_terminal: self.a.nuf,
                slack: self.a.s,
                soft_rows: self
                    .rows
                    .iter()
                    .map(|r| r.iter().filter(|x| x.soft.is_some()).count())
                    .collect(),
                solve: FunctionId(4),
                check: fc,
                start: fs,
                iterate: fi,
                finish: ff,
                warm: self.s.warm,
                status_primal: self.s.primal,
                status_dual: self.s.dual,
                status_start: self.s.start,
                status_capped: self.s.capped,
                status_finite: self.s.finite,
                status_factored: self.s.status_factored,
                status_code: self.s.code,
                status_iterations: self.s.iterations,
                params_ok: self.s.params_ok,
            },
        }
    }

    pub(super) fn iterate_fn(&mut self) -> Function {
        self.t.set_scalar(self.s.factored, Sym::ONE);
        match self.factorization {
            Factorization::Riccati => self.riccati_step(),
            _ => self.schur_step(),
        }
        // A pivot that is not positive gives no direction: nothing moves and
        // the iteration is capped (the reference's rule).
        let (factored, capped, status_factored) =
            (self.s.factored, self.s.capped, self.s.status_factored);
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        me.if_then(
            |t| (t.load_scalar(factored), CondKind::Gt, Sym::C(0.5)),
            |t| {
                std::mem::swap(t, &mut self.t);
                self.line_search();
                let step = self.s.step;
                let mut inner = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
                inner.if_then(
                    |t| (t.load_scalar(step), CondKind::Gt, Sym::ZERO),
                    |t| {
                        std::mem::swap(t, &mut self.t);
                        self.accept_step();
                        std::mem::swap(t, &mut self.t);
                    },
                    |_| {},
                );
                self.t = inner;
                std::mem::swap(t, &mut self.t);
            },
            |t| {
                t.comment("no direction: a pivot was not positive");
                t.set_scalar(capped, Sym::ONE);
                t.set_scalar(status_factored, Sym::ZERO);
            },
        );
        self.t = me;
        let it = self.s.iterations;
        self.t.block("count the iteration", |t| {
            let n = t.load_scalar(it);
            let n1 = t.add(n, Sym::ONE);
            t.set_scalar(it, n1);
        });
        Function {
            name: "iterate".into(),
            doc: "One infeasible-start Newton iteration with the bounded line search (as fastmpc_codegen::reference::ReferenceSolver::iterate).".into(),
            body: self.t.take_body(),
            public: true,
        }
    }
}
