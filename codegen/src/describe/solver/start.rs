//! The start of a solve (docs/method.md section 2, "warm start"): x(0) = x0,
//! the tracking cost, the warm start (the previous solution shifted by one
//! stage) or a cold start, pulled strictly inside the hard boxes, phase 1
//! (`phase1.rs`: inside the other hard rows), and the soft rows' slacks
//! raised above their violation; then the residual at the starting point.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::algorithm::{PULL_INSIDE, SLACK_MARGIN};
use crate::describe::ir::*;
use crate::describe::linalg::{self};
use crate::describe::trace::{CondKind, Knowledge, Stage, Sym, Tracer};
use crate::spec::problem::Value;

use super::residual::ResidualAt;
use super::{Desc, model_syms, state_weight_syms};
use crate::spec::problem::ModelMatrix;

impl Desc<'_> {
    pub(super) fn start_fn(&mut self) -> Function {
        let (nx, nu, th) = (self.nx, self.nu, self.horizon);
        let (ax, adu, anu) = (self.a.x, self.a.du, self.a.nu);
        let x0 = self.par.x0;
        let w = self.par.w;
        self.t.block("x(0) = x0", |t| {
            for i in 0..nx {
                let v = t.load_param(x0, None, i);
                t.store(ax, StageIndex::Fixed(0), i, v);
            }
        });
        if self.p.tracking {
            let (lin, target, weights, p) = (self.a.lin, self.par.target, self.par.weights, self.p);
            // g(k) = -2 Q xS (each product as the reference forms it).
            let store_lin =
                |t: &mut Tracer, terminal: bool, xs_at: Option<StageIndex>, to: StageIndex| {
                    let m = state_weight_syms(t, p, weights, terminal);
                    let xs: Vec<Sym> = (0..nx).map(|i| t.load_param(target, xs_at, i)).collect();
                    let v = linalg::mat_vec(t, &m, &xs);
                    for (i, vi) in v.into_iter().enumerate() {
                        let g = t.mul(Sym::C(-2.0), vi);
                        t.store(lin, to, i, g);
                    }
                };
            if p.runtime.per_stage_reference {
                self.t.for_stages(
                    "linear cost of tracking (eq. 11): -2 Q xS(k), k = 1..T-1",
                    0,
                    th - 1,
                    false,
                    |t, st| store_lin(t, false, Some(st.here()), st.here()),
                );
                self.t
                    .block("linear cost of tracking (eq. 11): -2 Qf xS(T)", |t| {
                        let last = StageIndex::Fixed(th - 1);
                        store_lin(t, true, Some(last), last)
                    });
            } else {
                self.t
                    .block("linear cost of tracking (eq. 11): -2 Q xS, -2 Qf xS", |t| {
                        store_lin(t, false, None, StageIndex::Fixed(0));
                        store_lin(t, true, None, StageIndex::Fixed(1));
                    });
            }
        }
        let (a_value, a_kernel) = (
            self.p.model.a.clone(),
            self.kernel_mat_vec(super::dense::Model::A),
        );
        let (problem, model) = (self.p, self.par.model);
        // A(k) x with the step's A (run-time entries loaded at `step`).
        let a_x = |t: &mut Tracer, x: &[Sym], step: StageIndex| {
            a_kernel.apply(t, &a_value, false, x).unwrap_or_else(|| {
                let a = model_syms(t, problem, model, ModelMatrix::A, step);
                linalg::mat_vec(t, &a, x)
            })
        };
        let nuf = self.a.nuf;
        // Allocated only where the spec warm-starts (`solver.warm_start`).
        let warm = self.s.warm;
        let nf = self.nf;
        // The warm branch and the cold branch, traced into an if/else.
        let mut me = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        let cold = |t: &mut Tracer| {
            t.comment("cold start: du = 0, x(k+1) = A x(k) + w, nu = 0");
            t.for_stages("du(k) = 0", 0, th, false, |t, st| {
                for j in 0..nu {
                    t.store(adu, st.here(), j, Sym::ZERO);
                }
            });
            t.for_stages("x(k+1) = A x(k) + w", 0, th, false, |t, st| {
                let xk: Vec<Sym> = (0..nx).map(|i| t.load(ax, st.here(), i)).collect();
                let ax_k = a_x(t, &xk, st.here());
                for (i, v) in ax_k.into_iter().enumerate() {
                    let wi = t.load_param(w, None, i);
                    let s = t.add(v, wi);
                    t.store(ax, st.at(1), i, s);
                }
            });
            t.for_stages("nu = 0", 0, th, false, |t, st| {
                for i in 0..nx {
                    t.store(anu, st.here(), i, Sym::ZERO);
                }
            });
            if let Some(nuf) = nuf {
                for r in 0..nf {
                    t.store(nuf, StageIndex::Fixed(0), r, Sym::ZERO);
                }
            }
        };
        if let Some(warm) = warm {
            me.if_then(
                |t| (t.load_scalar(warm), CondKind::Gt, Sym::C(0.5)),
                |t| {
                    t.comment("warm start: shift the previous solution by one stage");
                    let xt: Vec<Sym> = (0..nx)
                        .map(|i| t.load(ax, StageIndex::Fixed(th), i))
                        .collect();
                    // x(T+1) = A(T-1) x(T) + w: the last step's model.
                    let axt = a_x(t, &xt, StageIndex::Fixed(th - 1));
                    let new_xt: Vec<Sym> = axt
                        .into_iter()
                        .enumerate()
                        .map(|(i, v)| {
                            let wi = t.load_param(w, None, i);
                            t.add(v, wi)
                        })
                        .collect();
                    t.for_stages("du(k) = du(k+1)", 0, th - 1, false, |t, st| {
                        for j in 0..nu {
                            let v = t.load(adu, st.at(1), j);
                            t.store(adu, st.here(), j, v);
                        }
                    });
                    t.block("du(T-1) = 0", |t| {
                        for j in 0..nu {
                            t.store(adu, StageIndex::Fixed(th - 1), j, Sym::ZERO);
                        }
                    });
                    t.for_stages("x(k) = x(k+1)", 1, th, false, |t, st| {
                        for i in 0..nx {
                            let v = t.load(ax, st.at(1), i);
                            t.store(ax, st.here(), i, v);
                        }
                    });
                    t.block("x(T) = A x(T) + w", |t| {
                        for (i, v) in new_xt.iter().enumerate() {
                            t.store(ax, StageIndex::Fixed(th), i, *v);
                        }
                    });
                    t.for_stages(
                        "nu(k) = nu(k+1), the last block kept",
                        0,
                        th - 1,
                        false,
                        |t, st| {
                            for i in 0..nx {
                                let v = t.load(anu, st.at(1), i);
                                t.store(anu, st.here(), i, v);
                            }
                        },
                    );
                },
                cold,
            );
        } else {
            cold(&mut me);
        }
        self.t = me;
        if let Some(warm) = warm {
            self.t.set_scalar(warm, Sym::ONE);
        }
        // Pull the start strictly inside the hard boxes.
        self.per_stage(
            "pull inside the hard boxes",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.pull_inside(st),
        );
        // Phase 1: inside the hard rows that are not boxes.
        if (0..=th).any(|k| self.has_projected_rows(k)) {
            self.per_stage(
                "phase 1: project onto the hard rows the start breaks, clip the boxes again",
                0..th + 1,
                Self::stage_sig,
                false,
                &mut |d, st| {
                    if d.has_projected_rows(st.representative()) {
                        d.phase1(st)
                    }
                },
            );
        }
        // Slacks of the soft rows.
        if self.a.s.is_some() {
            self.per_stage(
                "slacks: s_i = max(a_i' z - f_i, 0) + margin",
                0..th + 1,
                Self::stage_sig,
                false,
                &mut |d, st| d.init_slacks(st),
            );
        }
        self.t.set_scalar(self.s.capped, Sym::ZERO);
        self.t.set_scalar(self.s.status_factored, Sym::ONE);
        self.t.set_scalar(self.s.moved, Sym::ZERO);
        self.t.set_scalar(self.s.iterations, Sym::ZERO);
        self.reset_point_sums();
        self.per_stage(
            "the residual at the starting point",
            0..th + 1,
            Self::stage_sig,
            false,
            &mut |d, st| d.point_residual(st, ResidualAt::Start),
        );
        let (res2, start, start2) = (self.s.res2, self.s.start, self.s.start2);
        self.t.block("status: residual norm at the start", |t| {
            let r = t.load_scalar(res2);
            t.set_scalar(start2, r);
            let n = t.sqrt(r);
            t.set_scalar(start, n);
        });
        Function {
            name: "start".into(),
            doc: "Start of a solve: x(0) = x0, the tracking cost, the warm start (shifted previous solution) or a cold start, pulled inside the hard boxes, and the soft-row slacks (as fastmpc_codegen::reference::ReferenceSolver::start).".into(),
            body: self.t.take_body(),
            public: true,
        }
    }

    pub(super) fn pull_inside(&mut self, st: Stage) {
        let k = st.representative();
        let rows = self.rows[k].clone();
        let mut z = self.load_z(st, k, self.a.x, self.a.du);
        for c in self.live(k) {
            let mut lowers = Vec::new();
            let mut uppers = Vec::new();
            for r in rows
                .iter()
                .filter(|r| r.soft.is_none() && r.terms.len() == 1 && r.terms[0].0 == c)
            {
                match r.terms[0].1 {
                    Value::Fixed(1.0) => uppers.push(self.value(r.rhs, st)),
                    Value::Fixed(-1.0) => {
                        let f = self.value(r.rhs, st);
                        lowers.push(self.t.neg(f));
                    }
                    _ => {}
                }
            }
            if lowers.is_empty() && uppers.is_empty() {
                continue;
            }
            let pick = |t: &mut Tracer, v: &[Sym], upper: bool| {
                let mut acc: Option<Sym> = None;
                for &b in v {
                    acc = Some(match acc {
                        None => b,
                        Some(a) if upper => t.min(a, b),
                        Some(a) => t.max(a, b),
                    });
                }
                acc
            };
            let l = pick(&mut self.t, &lowers, false);
            let u = pick(&mut self.t, &uppers, true);
            let frac = Sym::C(PULL_INSIDE);
            let one_sided_margin = |t: &mut Tracer, b: Sym| {
                let nb = t.neg(b);
                let ab = t.max(b, nb);
                let m = t.max(Sym::ONE, ab);
                t.mul(frac, m)
            };
            let v = z[c];
            let clipped = match (l, u) {
                (Some(l), Some(u)) => {
                    let width = self.t.sub(u, l);
                    let m = self.t.mul(frac, width);
                    let lo = self.t.add(l, m);
                    let hi = self.t.sub(u, m);
                    let a = self.t.max(v, lo);
                    let clipped = self.t.min(a, hi);
                    // nothing when the box has no interior
                    match width {
                        Sym::C(wd) if wd > 0.0 => clipped,
                        Sym::C(_) => v,
                        Sym::T(_) => {
                            self.store_col(st, c, clipped, Some(width));
                            continue;
                        }
                    }
                }
                (Some(l), None) => {
                    let m = one_sided_margin(&mut self.t, l);
                    let lo = self.t.add(l, m);
                    self.t.max(v, lo)
                }
                (None, Some(u)) => {
                    let m = one_sided_margin(&mut self.t, u);
                    let hi = self.t.sub(u, m);
                    self.t.min(v, hi)
                }
                (None, None) => continue,
            };
            z[c] = clipped;
            self.store_col(st, c, clipped, None);
        }
    }

    /// Zero the sums a residual formed from the point adds to.
    pub(super) fn reset_point_sums(&mut self) {
        for v in [
            self.s.res2,
            self.s.rp2,
            self.s.rd2,
            self.s.broken,
            self.s.floor2,
        ] {
            self.t.set_scalar(v, Sym::ZERO);
        }
    }

    /// Store one z column, only when `width > 0` if given.
    pub(super) fn store_col(&mut self, st: Stage, c: usize, v: Sym, width: Option<Sym>) {
        let (ax, adu, nx) = (self.a.x, self.a.du, self.nx);
        let store = move |t: &mut Tracer| {
            if c < nx {
                t.store(ax, st.here(), c, v)
            } else {
                t.store(adu, st.here(), c - nx, v)
            }
        };
        match width {
            None => store(&mut self.t),
            Some(wd) => self
                .t
                .if_then(|_| (wd, CondKind::Gt, Sym::ZERO), store, |_| {}),
        }
    }

    pub(super) fn init_slacks(&mut self, st: Stage) {
        let k = st.representative();
        let rows = self.rows[k].clone();
        let z = self.load_z(st, k, self.a.x, self.a.du);
        let s_arr = self.a.s.expect("soft rows have slacks");
        for r in &rows {
            let Some((_, si)) = r.soft else { continue };
            let (terms, f) = self.row_numbers(r, st);
            let az = self.row_dot(&terms, &z);
            let viol = self.t.sub(az, f);
            let pos = self.t.max(viol, Sym::ZERO);
            let s = self.t.add(pos, Sym::C(SLACK_MARGIN));
            self.t.store(s_arr, st.here(), si, s);
        }
    }
}
