//! Clarabel 0.11 on the exported flat QP, two rows:
//!
//! - `clarabel+setup`: every step builds a new `DefaultSolver` (its setup:
//!   equilibration, KKT assembly, symbolic factorisation) and solves;
//! - `clarabel` ("solve-only"): one solver is set up on the first instance;
//!   every step overwrites its P, q, A and b in place (`update_data`, same
//!   sparsity pattern) and solves. Clarabel has no warm start: each solve
//!   starts from its own initial point; only the setup is saved.
//!
//! Both use Clarabel's default tolerances with presolve off (data updates
//! need it off, and the QP has no infinite bound for it to remove: those are
//! left out below). Forming the flat QP from the parameters and converting it
//! into Clarabel's cones is not timed.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SupportedConeT, ZeroConeT,
};
use fastmpc_codegen::Problem;
use fastmpc_codegen::export::{Csc, FlatQp, INFINITE_BOUND};

use super::StepSolver;
use crate::commands::bench::suite::instances::Instance;

/// A flat QP as Clarabel takes it: `min 1/2 x'Px + q'x, Ax + s = b, s in K`.
/// Rows `l = u` go to the zero cone; each finite side of the other rows is
/// one nonnegative-cone row (`a'x <= u` as `a'x + s = u`, `a'x >= l` as
/// `-a'x + s = -l`).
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
        // Each Clarabel row: (flat row, sign, right-hand side).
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

    /// A Clarabel solver set up on this QP.
    pub fn setup(&self) -> Result<DefaultSolver<f64>, String> {
        DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, settings())
            .map_err(|e| format!("Clarabel setup: {e}"))
    }
}

fn clarabel_csc(c: Csc) -> CscMatrix<f64> {
    CscMatrix::new(c.nrows, c.ncols, c.colptr, c.rowval, c.nzval)
}

/// Clarabel's defaults, quiet, presolve off (see the module doc).
pub fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .expect("valid Clarabel settings")
}

/// One of the two Clarabel rows.
pub struct ClarabelBench {
    reuse_setup: bool,
    qps: Vec<ClarabelQp>,
    solver: Option<DefaultSolver<f64>>,
    x: Vec<f64>,
}

impl ClarabelBench {
    /// A new solver every step.
    pub fn with_setup() -> ClarabelBench {
        ClarabelBench {
            reuse_setup: false,
            qps: Vec::new(),
            solver: None,
            x: Vec::new(),
        }
    }

    /// One solver, its data updated every step.
    pub fn solve_only() -> ClarabelBench {
        ClarabelBench {
            reuse_setup: true,
            ..ClarabelBench::with_setup()
        }
    }
}

impl StepSolver for ClarabelBench {
    fn prepare(&mut self, problem: &Problem, instances: &[Instance]) -> Result<(), String> {
        self.qps = instances.iter().map(|i| ClarabelQp::new(&i.flat)).collect();
        if let Some(first) = self.qps.first() {
            if let Some(k) = self.qps.iter().position(|q| !first.same_structure(q)) {
                return Err(format!(
                    "{}: the flat QP of step {k} has another structure than step 0's",
                    problem.name
                ));
            }
            self.solver = Some(first.setup()?);
        }
        self.x = vec![0.0; problem.nz()];
        Ok(())
    }

    fn reset(&mut self) {}

    fn step(&mut self, index: usize) {
        // Every instance has step 0's structure (checked in prepare), on
        // which setup succeeded: neither call below can fail.
        let qp = &self.qps[index];
        if !self.reuse_setup {
            self.solver = Some(qp.setup().expect("set up as step 0 was"));
        }
        let solver = self.solver.as_mut().expect("set up in prepare");
        if self.reuse_setup {
            solver
                .update_data(&qp.p.nzval, &qp.q, &qp.a.nzval, &qp.b)
                .expect("presolve is off and the pattern is step 0's");
        }
        solver.solve();
        let n = self.x.len();
        self.x.copy_from_slice(&solver.solution.x[..n]);
    }

    fn z(&self) -> Vec<f64> {
        self.x.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::bench::suite::instances::closed_loop;
    use crate::commands::bench::suite::problems::ProblemId;

    /// Clarabel on the converted QP finds the barrier method's solution with
    /// kappa driven to 1e-8 (the reference solver's continuation), on
    /// instances of every bench family, and the update path (one set-up
    /// solver, new values) gives what a fresh setup gives.
    #[test]
    fn converted_qp_solves_to_the_continuation_solution() {
        for id in [ProblemId::AxisT10, ProblemId::Planar, ProblemId::Masses] {
            let problem = id.load().expect("the bench spec");
            let instances = closed_loop(id, &problem, 12);
            let mut solve_only = ClarabelBench::solve_only();
            solve_only.prepare(&problem, &instances).expect("prepares");
            for index in [3, 11] {
                let converged =
                    fastmpc_codegen::reference::converge(&problem, &instances[index].params, 1e-8);
                assert!(
                    converged.converged,
                    "{}: the continuation settles",
                    id.key()
                );
                let z = converged.solver.z();
                let scale = z.iter().fold(1.0f64, |m, x| m.max(x.abs()));

                let mut fresh = ClarabelBench::with_setup();
                fresh.prepare(&problem, &instances).expect("prepares");
                fresh.step(index);
                solve_only.step(index);
                for (what, x) in [("setup", fresh.z()), ("solve-only", solve_only.z())] {
                    let diff = x
                        .iter()
                        .zip(z.iter())
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    assert!(
                        diff <= 1e-5 * scale,
                        "{} step {index} ({what}): Clarabel differs from the continuation by {diff:.2e}",
                        id.key()
                    );
                }
            }
        }
    }
}
