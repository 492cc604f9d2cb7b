//! Clarabel 0.11 on the exported flat QP (feature `clarabel`): the one
//! conversion of a [`FlatQp`] into Clarabel's form, used by the benchmark
//! (`fastmpc bench`, runtime/src/bench/solvers/clarabel.rs) and by the golden
//! tests (tests/src/lib.rs).
//!
//! Converting ([`ClarabelQp::new`]) is kept apart from setting up a solver
//! ([`ClarabelQp::setup`]: equilibration, KKT assembly, symbolic
//! factorisation) and from solving (`IPSolver::solve` on the set-up solver),
//! so a caller can time setup and solve separately, or set up once and
//! overwrite the data in place (`DefaultSolver::update_data`, same sparsity
//! pattern, presolve off). [`solve`] does all three once. The settings
//! (tolerances, verbosity, presolve) are the caller's.
//!
//! The `clarabel` crate is re-exported, so callers name its settings, solver
//! and status types through this module without a dependency of their own.

pub use clarabel;
pub use clarabel::solver::SolverStatus;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SupportedConeT, ZeroConeT,
};

use crate::instance::export::{Csc, FlatQp, INFINITE_BOUND};

/// A flat QP as Clarabel takes it: `min 1/2 x'Px + q'x, Ax + s = b, s in K`.
/// Rows `l = u` go to the zero cone; each finite side of the other rows is
/// one nonnegative-cone row (`a'x <= u` as `a'x + s = u`, `a'x >= l` as
/// `-a'x + s = -l`); infinite sides (`|bound| >= INFINITE_BOUND`, 1e20) are
/// left out.
#[derive(Debug, Clone)]
pub struct ClarabelQp {
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
}

impl ClarabelQp {
    pub fn new(qp: &FlatQp) -> ClarabelQp {
        // Each Clarabel row: (flat row, sign, rhs) meaning sign * a'x + s = rhs.
        let mut equalities = Vec::new();
        let mut inequalities = Vec::new();
        for r in 0..qp.m {
            let (l, u) = (qp.l[r], qp.u[r]);
            if l == u {
                equalities.push((r, 1.0, u));
                continue;
            }
            if u < INFINITE_BOUND {
                inequalities.push((r, 1.0, u));
            }
            if l > -INFINITE_BOUND {
                inequalities.push((r, -1.0, -l));
            }
        }
        let cones = vec![
            ZeroConeT(equalities.len()),
            NonnegativeConeT(inequalities.len()),
        ];
        let rows: Vec<(usize, f64, f64)> = equalities.into_iter().chain(inequalities).collect();
        // The Clarabel rows (index, sign) each flat row becomes.
        let mut copies: Vec<Vec<(usize, f64)>> = vec![Vec::new(); qp.m];
        for (i, &(r, sign, _)) in rows.iter().enumerate() {
            copies[r].push((i, sign));
        }
        let entries =
            qp.a.entries()
                .flat_map(|(r, c, v)| copies[r].iter().map(move |&(i, sign)| (i, c, sign * v)))
                .collect();
        ClarabelQp {
            p: clarabel_csc(Csc::from_triplets(qp.n, qp.n, qp.p.entries().collect())),
            q: qp.q.clone(),
            a: clarabel_csc(Csc::from_triplets(rows.len(), qp.n, entries)),
            b: rows.iter().map(|r| r.2).collect(),
            cones,
        }
    }

    /// Whether `other` has the same sparsity pattern and cones (so its
    /// values can overwrite this one's in a set-up solver).
    pub fn same_structure(&self, other: &ClarabelQp) -> bool {
        let same = |x: &CscMatrix<f64>, y: &CscMatrix<f64>| {
            (x.m, x.n, &x.colptr, &x.rowval) == (y.m, y.n, &y.colptr, &y.rowval)
        };
        same(&self.p, &other.p)
            && same(&self.a, &other.a)
            && format!("{:?}", self.cones) == format!("{:?}", other.cones)
    }

    /// A Clarabel solver set up on this QP with `settings` (not yet solved).
    pub fn setup(&self, settings: DefaultSettings<f64>) -> Result<DefaultSolver<f64>, String> {
        DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, settings)
            .map_err(|e| format!("Clarabel setup: {e}"))
    }
}

fn clarabel_csc(c: Csc) -> CscMatrix<f64> {
    CscMatrix::new(c.nrows, c.ncols, c.colptr, c.rowval, c.nzval)
}

/// Clarabel's answer for a flat QP.
#[derive(Debug, Clone)]
pub struct ClarabelSolution {
    pub status: SolverStatus,
    /// `(z, s)`.
    pub x: Vec<f64>,
    /// `1/2 x'Px + q'x` at `x`.
    pub objective: f64,
}

impl ClarabelSolution {
    pub fn solved(&self) -> bool {
        self.status == SolverStatus::Solved
    }
}

/// Solve `min 1/2 x'Px + q'x, l <= Ax <= u` with Clarabel once: convert
/// ([`ClarabelQp::new`]), set up with `settings`, solve. Errs only when the
/// setup fails (inconsistent dimensions or settings).
pub fn solve(qp: &FlatQp, settings: DefaultSettings<f64>) -> Result<ClarabelSolution, String> {
    let mut solver = ClarabelQp::new(qp).setup(settings)?;
    solver.solve();
    let x = solver.solution.x.clone();
    Ok(ClarabelSolution {
        status: solver.solution.status,
        objective: qp.objective(&x),
        x,
    })
}
