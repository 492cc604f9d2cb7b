//! The problem's numbers as symbols of one stage: the model, the weights,
//! the rows and their values, the stage blocks of z, and the small products
//! (`2H z`, `C' nu`) every phase builds from; loads and stores of packed
//! blocks. What the phases (one module each) are written in.

use crate::describe::ir::*;
use crate::describe::linalg::{self, SymMat, packed, packed_strict};
use crate::describe::trace::{Knowledge, Stage, Sym, Tracer};
use crate::spec::problem::{ModelEntry, ModelMatrix, Problem, Value};

use super::{Desc, Row, dense};

/// The parameters of a run-time model (`[model] runtime`).
#[derive(Debug, Clone, Copy)]
pub(in crate::describe) struct ModelParams {
    pub(in crate::describe) a: Option<ParamId>,
    pub(in crate::describe) b: Option<ParamId>,
}

/// `A(k)` (`B(k)`) of the dynamics step at `stage` as symbols: entries the
/// spec fixes are numbers (so they fold), run-time ones are loads of their
/// parameter (`stage` only when the model is time-varying).
pub(in crate::describe) fn model_syms(
    t: &mut Tracer,
    p: &Problem,
    par: ModelParams,
    m: ModelMatrix,
    stage: StageIndex,
) -> SymMat {
    let cols = match m {
        ModelMatrix::A => p.nx(),
        ModelMatrix::B => p.nu(),
    };
    let at = p.runtime.time_varying.then_some(stage);
    (0..p.nx())
        .map(|i| {
            (0..cols)
                .map(|j| match p.model_entry(m, i, j) {
                    ModelEntry::Fixed(v) => Sym::C(v),
                    ModelEntry::Runtime { matrix, index } => {
                        let id = match matrix {
                            ModelMatrix::A => par.a,
                            ModelMatrix::B => par.b,
                        }
                        .expect("a run-time matrix has its parameter");
                        t.load_param(id, at, index)
                    }
                })
                .collect()
        })
        .collect()
}

/// The parameters of run-time diagonal weights (`[cost] runtime`).
#[derive(Debug, Clone, Copy)]
pub(in crate::describe) struct WeightParams {
    pub(in crate::describe) q: Option<ParamId>,
    pub(in crate::describe) r: Option<ParamId>,
    pub(in crate::describe) qf: Option<ParamId>,
}

/// `Q` (`Qf` when `terminal`) as symbols: the spec's numbers, or loads of
/// the run-time diagonal (one axis's, the same for every axis).
pub(in crate::describe) fn state_weight_syms(
    t: &mut Tracer,
    p: &Problem,
    par: WeightParams,
    terminal: bool,
) -> SymMat {
    let rt = &p.runtime;
    let (fixed, param) = match (terminal, rt.qf, rt.qf_follows_q) {
        (true, true, _) => (&p.qf, par.qf),
        (true, false, true) => (&p.qf, par.q),
        (true, false, false) => (&p.qf, None),
        (false, _, _) => (&p.q, if rt.q { par.q } else { None }),
    };
    let n = p.axis_states();
    (0..p.nx())
        .map(|i| {
            (0..p.nx())
                .map(|j| match param {
                    // A zero weight stays a structural zero (the check
                    // holds it at 0).
                    Some(id) if i == j && fixed[(i, i)] > 0.0 => t.load_param(id, None, i % n),
                    _ => Sym::C(fixed[(i, j)]),
                })
                .collect()
        })
        .collect()
}

impl Desc<'_> {
    /// Stage class: rows and live variables are the same within a class.
    pub(super) fn class(&self, k: usize) -> usize {
        if self.options.unroll_horizon {
            k
        } else if k == 0 {
            0
        } else if k < self.horizon {
            1
        } else {
            2
        }
    }

    /// Runs of consecutive stages in `range` with the same signature.
    pub(super) fn groups(
        &self,
        range: std::ops::Range<usize>,
        sig: impl Fn(usize) -> Vec<usize>,
    ) -> Vec<(usize, usize)> {
        let mut out: Vec<(usize, usize)> = Vec::new();
        for k in range {
            match out.last_mut() {
                Some((_, end)) if *end == k && sig(k - 1) == sig(k) => *end = k + 1,
                _ => out.push((k, k + 1)),
            }
        }
        out
    }

    /// Trace `f` for every stage of `range`, one loop per group.
    pub(super) fn per_stage(
        &mut self,
        what: &str,
        range: std::ops::Range<usize>,
        sig: impl Fn(&Self, usize) -> Vec<usize>,
        reverse: bool,
        f: &mut dyn FnMut(&mut Self, Stage),
    ) {
        let mut groups = self.groups(range, |k| sig(self, k));
        if reverse {
            groups.reverse();
        }
        for (a, b) in groups {
            let comment = if b - a == 1 {
                format!("{what}: stage {a}")
            } else {
                format!("{what}: stages {a}..{b}")
            };
            // The tracer's closure gets the tracer; `f` needs all of `self`:
            // lend the tracer back into `self` around each call.
            // On dense kernels each stage group is a function of its own:
            // gcc's time grows faster than a function's length.
            let apart = self.dense_riccati();
            let mut t = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
            let mut trace = |t: &mut Tracer| {
                t.for_stages(comment.clone(), a, b, reverse, |tt, st| {
                    std::mem::swap(tt, &mut self.t);
                    f(self, st);
                    std::mem::swap(tt, &mut self.t);
                })
            };
            if apart {
                t.out_of_line(comment.clone(), &mut trace);
            } else {
                trace(&mut t);
            }
            self.t = t;
        }
    }

    /// `A(k)` (`B(k)`) of the dynamics step at `st` shifted by `offset`.
    pub(super) fn model_mat(&mut self, m: ModelMatrix, st: Stage, offset: isize) -> SymMat {
        let par = self.par.model;
        model_syms(&mut self.t, self.p, par, m, st.at(offset))
    }

    pub(super) fn stage_sig(&self, k: usize) -> Vec<usize> {
        vec![self.class(k)]
    }

    pub(super) fn pair_sig(&self, k: usize) -> Vec<usize> {
        vec![self.class(k), self.class(k + 1)]
    }

    pub(super) fn live(&self, k: usize) -> Vec<usize> {
        let mut v = Vec::new();
        if k >= 1 {
            v.extend(0..self.nx);
        }
        if k < self.horizon {
            v.extend(self.nx..self.nx + self.nu);
        }
        v
    }

    pub(super) fn value(&mut self, v: Value, st: Stage) -> Sym {
        match v {
            Value::Fixed(c) => Sym::C(c),
            Value::Bound { slot, negate } => {
                let b = self.t.load_param(self.par.bounds[slot], None, 0);
                if negate { self.t.neg(b) } else { b }
            }
            Value::Polytope { group, row, col } => {
                let dims = self.p.polytopes[group].states.len();
                match col {
                    Some(c) => {
                        self.t
                            .load_param(self.par.poly_a[group], Some(st.at(-1)), row * dims + c)
                    }
                    None => self
                        .t
                        .load_param(self.par.poly_b[group], Some(st.at(-1)), row),
                }
            }
        }
    }

    /// z_k in uniform columns (x then du); columns not of this stage are 0.
    pub(super) fn load_z(&mut self, st: Stage, k: usize, x: ArrayId, du: ArrayId) -> Vec<Sym> {
        let mut z = vec![Sym::ZERO; self.nx + self.nu];
        for c in self.live(k) {
            z[c] = if c < self.nx {
                self.t.load(x, st.here(), c)
            } else {
                self.t.load(du, st.here(), c - self.nx)
            };
        }
        z
    }

    pub(super) fn store_z(&mut self, st: Stage, k: usize, x: ArrayId, du: ArrayId, z: &[Sym]) {
        for c in self.live(k) {
            if c < self.nx {
                self.t.store(x, st.here(), c, z[c]);
            } else {
                self.t.store(du, st.here(), c - self.nx, z[c]);
            }
        }
    }

    /// Row coefficients (uniform columns) and right-hand side.
    pub(super) fn row_numbers(&mut self, row: &Row, st: Stage) -> (Vec<(usize, Sym)>, Sym) {
        let terms = row
            .terms
            .iter()
            .map(|&(c, v)| (c, self.value(v, st)))
            .collect();
        let rhs = self.value(row.rhs, st);
        (terms, rhs)
    }

    pub(super) fn row_dot(&mut self, terms: &[(usize, Sym)], z: &[Sym]) -> Sym {
        let mut acc = Sym::ZERO;
        for &(c, a) in terms {
            acc = self.t.fma(acc, a, z[c]);
        }
        acc
    }

    pub(super) fn kappa(&self) -> Sym {
        Sym::C(self.p.settings.kappa)
    }

    pub(super) fn h_block(&mut self, k: usize) -> SymMat {
        let n = self.nx + self.nu;
        let mut h = linalg::zeros(n, n);
        if k >= 1 {
            let terminal = k == self.horizon;
            let q = state_weight_syms(&mut self.t, self.p, self.par.weights, terminal);
            for i in 0..self.nx {
                h[i][..self.nx].copy_from_slice(&q[i]);
            }
        }
        if k < self.horizon {
            let rt = &self.p.runtime;
            for i in 0..self.nu {
                for j in 0..self.nu {
                    h[self.nx + i][self.nx + j] = match self.par.weights.r {
                        Some(r) if rt.r && i == j => {
                            self.t.load_param(r, None, i % self.p.axis_inputs())
                        }
                        _ => Sym::C(self.p.r[(i, j)]),
                    };
                }
            }
        }
        h
    }

    /// Where stage `k`'s linear tracking cost is in `linear_cost`: per
    /// stage at k-1 with a per-stage reference, else 0 (Q xS) or 1 (Qf xS).
    pub(super) fn lin_stage(&self, st: Stage, k: usize) -> StageIndex {
        if self.p.runtime.per_stage_reference {
            st.at(-1)
        } else {
            StageIndex::Fixed(usize::from(k == self.horizon))
        }
    }

    /// `2 H_k v + g_k` (g only when `with_g`).
    pub(super) fn two_h(&mut self, st: Stage, k: usize, v: &[Sym], with_g: bool) -> Vec<Sym> {
        let h = self.h_block(k);
        let n = self.nx + self.nu;
        let mut out = vec![Sym::ZERO; n];
        for c in self.live(k) {
            let mut acc = Sym::ZERO;
            for j in self.live(k) {
                let two = self.t.mul(Sym::C(2.0), h[c][j]);
                acc = self.t.fma(acc, two, v[j]);
            }
            if with_g && self.p.tracking && c < self.nx {
                let g = self.t.load(self.a.lin, self.lin_stage(st, k), c);
                acc = self.t.add(acc, g);
            }
            out[c] = acc;
        }
        out
    }

    /// `(C' m)_k` for multipliers `m` (dynamics blocks `mu`, terminal `mf`).
    pub(super) fn c_transpose(
        &mut self,
        k: usize,
        st: Stage,
        mu: ArrayId,
        mf: Option<ArrayId>,
    ) -> Vec<Sym> {
        let (nx, nu, th) = (self.nx, self.nu, self.horizon);
        let mut out = vec![Sym::ZERO; nx + nu];
        let a = self.model_mat(ModelMatrix::A, st, 0);
        let b = self.model_mat(ModelMatrix::B, st, 0);
        if k >= 1 {
            for (i, o) in out.iter_mut().enumerate().take(nx) {
                *o = self.t.load(mu, st.at(-1), i);
            }
        }
        if k < th {
            let m: Vec<Sym> = (0..nx).map(|i| self.t.load(mu, st.here(), i)).collect();
            if k >= 1 {
                let atm = self.model_kernel(dense::Model::A, true, &m);
                for j in 0..nx {
                    let v = match &atm {
                        Some(v) => v[j],
                        None => {
                            let col: Vec<Sym> = (0..nx).map(|i| a[i][j]).collect();
                            self.t.dot(&col, &m)
                        }
                    };
                    out[j] = self.t.sub(out[j], v);
                }
            }
            let btm = self.model_kernel(dense::Model::B, true, &m);
            for j in 0..nu {
                let v = match &btm {
                    Some(v) => v[j],
                    None => {
                        let col: Vec<Sym> = (0..nx).map(|i| b[i][j]).collect();
                        self.t.dot(&col, &m)
                    }
                };
                out[nx + j] = self.t.sub(out[nx + j], v);
            }
        }
        if k == th
            && let Some(mf) = mf
        {
            for (r, term) in self.p.terminal.clone().iter().enumerate() {
                let m = self.t.load(mf, StageIndex::Fixed(0), r);
                out[term.state] = self.t.add(out[term.state], m);
            }
        }
        out
    }

    // ---- the functions -----------------------------------------------------------

    pub(super) fn load_packed(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> SymMat {
        let mut m = linalg::zeros(n, n);
        for i in 0..n {
            for j in 0..=i {
                let v = self.t.load(arr, idx, packed(i, j));
                m[i][j] = v;
                m[j][i] = v;
            }
        }
        m
    }

    pub(super) fn load_strict(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> SymMat {
        let mut m = linalg::zeros(n, n);
        for i in 0..n {
            for j in 0..i {
                m[i][j] = self.t.load(arr, idx, packed_strict(i, j));
            }
        }
        m
    }

    pub(super) fn load_vec(&mut self, arr: ArrayId, idx: StageIndex, n: usize) -> Vec<Sym> {
        (0..n).map(|i| self.t.load(arr, idx, i)).collect()
    }

    /// Trace `f` inside a block scope of the tracer.
    pub(super) fn scoped(&mut self, comment: &str, f: &mut dyn FnMut(&mut Self)) {
        let mut t = std::mem::replace(&mut self.t, Tracer::new(Knowledge::new()));
        t.block(comment.to_string(), |tt| {
            std::mem::swap(tt, &mut self.t);
            f(self);
            std::mem::swap(tt, &mut self.t);
        });
        self.t = t;
    }
}

pub(super) fn pos(live: &[usize], c: usize) -> usize {
    live.iter()
        .position(|&x| x == c)
        .expect("column of a live variable")
}

pub(super) fn store_packed(t: &mut Tracer, arr: ArrayId, st: Stage, m: &SymMat) {
    for i in 0..m.len() {
        for j in 0..=i {
            t.store(arr, st.here(), packed(i, j), m[i][j]);
        }
    }
}
