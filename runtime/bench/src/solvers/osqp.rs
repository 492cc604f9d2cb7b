//! OSQP 0.6 on the exported flat QP (`l <= Ax <= u`, P upper triangle):
//! eps_abs = eps_rel = 1e-3, no polishing, warm-started. One OSQP problem is
//! set up on the first instance; every step updates q and the bounds, and P
//! and A only when their values changed since the previous instance (which
//! makes OSQP refactor its KKT matrix: the planar model's polytope rows),
//! then solves from the previous step's primal and dual solution (OSQP's own
//! warm start, kept across updates). Forming the flat QP is not timed.

use std::borrow::Cow;

use fastmpc_codegen::Problem;
use fastmpc_codegen::instance::export::{Csc, FlatQp, INFINITE_BOUND};

use super::StepSolver;
use crate::instances::Instance;

/// OSQP's infinity (`OSQP_INFTY`): a side beyond it is no constraint.
const OSQP_INFINITY: f64 = 1e30;

/// One step's data in OSQP's form.
struct OsqpData {
    p: Vec<f64>,
    q: Vec<f64>,
    a: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    /// Whether P or A differ from the previous instance's (the one pushed
    /// before: the previous step of the sequence or of the loop).
    matrices_changed: bool,
}

/// `c`'s pattern with other values, borrowed (no copy).
fn osqp_csc<'a>(c: &'a Csc, values: &'a [f64]) -> osqp::CscMatrix<'a> {
    osqp::CscMatrix {
        nrows: c.nrows,
        ncols: c.ncols,
        indptr: Cow::Borrowed(&c.colptr),
        indices: Cow::Borrowed(&c.rowval),
        data: Cow::Borrowed(values),
    }
}

/// The bench's tolerance (absolute and relative).
pub const EPS: f64 = 1e-3;

fn settings(eps: f64) -> osqp::Settings {
    osqp::Settings::default()
        .verbose(false)
        .eps_abs(eps)
        .eps_rel(eps)
        .polish(false)
        .warm_start(true)
}

pub struct OsqpBench {
    eps: f64,
    /// The first instance's flat QP: the structure every update keeps.
    structure: Option<FlatQp>,
    data: Vec<OsqpData>,
    problem: Option<osqp::Problem>,
    x: Vec<f64>,
}

impl Default for OsqpBench {
    fn default() -> Self {
        OsqpBench::with_eps(EPS)
    }
}

impl OsqpBench {
    /// OSQP at tolerance `eps` (the bench row: [`EPS`]).
    pub fn with_eps(eps: f64) -> OsqpBench {
        OsqpBench {
            eps,
            structure: None,
            data: Vec::new(),
            problem: None,
            x: Vec::new(),
        }
    }

    fn setup(&mut self) -> Result<(), String> {
        let (Some(qp), Some(first)) = (&self.structure, self.data.first()) else {
            return Ok(());
        };
        let problem = osqp::Problem::new(
            osqp_csc(&qp.p, &first.p),
            &first.q,
            osqp_csc(&qp.a, &first.a),
            &first.l,
            &first.u,
            &settings(self.eps),
        )
        .map_err(|e| format!("OSQP setup: {e:?}"))?;
        self.problem = Some(problem);
        Ok(())
    }
}

impl StepSolver for OsqpBench {
    fn clear(&mut self) {
        self.structure = None;
        self.data.clear();
        self.problem = None;
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        let flat = &instance.flat;
        if let Some(first) = &self.structure {
            let same = |x: &Csc, y: &Csc| (&x.colptr, &x.rowval) == (&y.colptr, &y.rowval);
            if !same(&flat.p, &first.p) || !same(&flat.a, &first.a) {
                return Err(format!(
                    "{}: the flat QP of step {} has another pattern than step 0's",
                    problem.name,
                    self.data.len()
                ));
            }
        }
        // Missing sides (1e20 in the flat QP) become OSQP's infinity.
        let side = |v: f64| {
            if v.abs() >= INFINITE_BOUND {
                v.signum() * OSQP_INFINITY
            } else {
                v
            }
        };
        let matrices_changed = self
            .data
            .last()
            .is_some_and(|previous| previous.p != flat.p.nzval || previous.a != flat.a.nzval);
        self.data.push(OsqpData {
            p: flat.p.nzval.clone(),
            q: flat.q.clone(),
            a: flat.a.nzval.clone(),
            l: flat.l.iter().map(|&l| side(l)).collect(),
            u: flat.u.iter().map(|&u| side(u)).collect(),
            matrices_changed,
        });
        if self.structure.is_none() {
            self.structure = Some(flat.clone());
            self.x = vec![0.0; problem.nz()];
            self.setup()?;
        }
        Ok(self.data.len() - 1)
    }

    /// A new OSQP problem: its first solve starts cold.
    fn reset(&mut self) {
        if let Err(message) = self.setup() {
            eprintln!("warning: {message}");
        }
    }

    fn step(&mut self, index: usize) {
        let (Some(problem), Some(qp)) = (&mut self.problem, &self.structure) else {
            return;
        };
        let data = &self.data[index];
        problem.update_lin_cost(&data.q);
        problem.update_bounds(&data.l, &data.u);
        if data.matrices_changed {
            problem.update_P_A(osqp_csc(&qp.p, &data.p), osqp_csc(&qp.a, &data.a));
        }
        let status = problem.solve();
        let x = match &status {
            osqp::Status::Solved(s)
            | osqp::Status::SolvedInaccurate(s)
            | osqp::Status::MaxIterationsReached(s)
            | osqp::Status::TimeLimitReached(s) => Some(s.x()),
            _ => None,
        };
        match x {
            Some(x) => {
                let n = self.x.len();
                self.x.copy_from_slice(&x[..n]);
            }
            None => self.x.fill(f64::NAN),
        }
    }

    fn z(&self) -> Vec<f64> {
        self.x.clone()
    }
}

/// The conversion: OSQP at a tight tolerance (it stops at its 4000
/// iterations before 1e-9), warm-started along the sequence through the
/// same updates as the bench row, finds Clarabel's solution (at its 1e-8
/// tolerances) to 1e-4 on every family. (At the bench's eps 1e-3 it can be
/// far off along weakly weighted directions, such as the acceleration
/// states of the axis model: that shows as its row's constraint
/// violation.) The bench runs it before its OSQP rows, as it checks the C
/// against the Rust before timing them.
pub fn conversion_finds_clarabels_solution() -> Result<(), String> {
    use crate::instances::closed_loop;
    use crate::problems::ProblemId;
    use crate::solvers::clarabel::ClarabelBench;
    for id in [ProblemId::AxisT20, ProblemId::Planar, ProblemId::Masses] {
        let problem = id.load()?;
        let instances = closed_loop(id, &problem, 12);
        let mut osqp = OsqpBench::with_eps(1e-9);
        let mut clarabel = ClarabelBench::solve_only();
        osqp.prepare(&problem, &instances)?;
        clarabel.prepare(&problem, &instances)?;
        osqp.reset();
        for index in 0..instances.len() {
            osqp.step(index);
            clarabel.step(index);
            let (a, b) = (osqp.z(), clarabel.z());
            let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            let diff = a
                .iter()
                .zip(&b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            if diff > 1e-4 * scale {
                return Err(format!(
                    "the OSQP conversion: {} step {index}: OSQP at eps 1e-9 is {diff:.2e} from Clarabel (scale {scale:.2})",
                    id.key()
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn tight_osqp_through_the_updates_finds_clarabels_solution() {
        super::conversion_finds_clarabels_solution().unwrap_or_else(|e| panic!("{e}"));
    }
}
