//! How far a solution breaks the problem's constraints, measured on z alone
//! (the same function for every solver, whatever its own variables).

use fastmpc_codegen::{Problem, StructuredQp};

/// The largest violation of the stage inequality rows and the terminal
/// equalities at one z.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Violation {
    /// Over every row; a soft row counts without its slack (`a'z - f`).
    pub all: f64,
    /// Over the hard rows and the terminal equalities only.
    pub hard: f64,
}

impl Violation {
    /// The larger of two, component by component.
    pub fn max(self, other: Violation) -> Violation {
        Violation {
            all: self.all.max(other.all),
            hard: self.hard.max(other.hard),
        }
    }
}

/// The violation of `z = (du(0), x(1), du(1), ..., x(T))` for one instance.
/// Not finite when z is not.
pub fn violation(problem: &Problem, qp: &StructuredQp, z: &[f64]) -> Violation {
    let mut v = Violation::default();
    let mut worse = |amount: f64, hard: bool| {
        let amount = if amount.is_nan() {
            f64::INFINITY
        } else {
            amount.max(0.0)
        };
        v.all = v.all.max(amount);
        if hard {
            v.hard = v.hard.max(amount);
        }
    };
    for (k, stage) in qp.stages.iter().enumerate() {
        let block = &z[problem.stage_offset(k)..][..problem.stage_vars(k).len()];
        for row in &stage.rows {
            let lhs: f64 = row.a.iter().zip(block).map(|(a, z)| a * z).sum();
            worse(lhs - row.rhs, row.soft.is_none());
        }
    }
    let terminal = &z[problem.stage_offset(problem.horizon)..][..problem.nx()];
    for (i, value) in qp.ef_rhs.iter().enumerate() {
        let lhs: f64 = qp.ef.row(i).iter().zip(terminal).map(|(a, x)| a * x).sum();
        worse((lhs - value).abs(), true);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::bench::suite::problems::ProblemId;

    /// The axis model: du, then (p, v, a, u) per stage; |v| <= 0.5 soft,
    /// |u| <= 0.37 hard, v(T) = 0.
    #[test]
    fn measures_hard_soft_and_terminal_rows() {
        let problem = ProblemId::AxisT10.load().expect("the axis spec");
        let mut params = fastmpc_codegen::Params::zeros(&problem);
        params.bounds = vec![-10.0, 10.0];
        let qp = StructuredQp::new(&problem, &params);
        let mut z = vec![0.0; problem.nz()];
        assert_eq!(violation(&problem, &qp, &z), Violation::default());

        let x = |k: usize| problem.stage_offset(k);
        z[x(3) + 1] = 0.75; // v(3) above its soft bound by 0.25
        let v = violation(&problem, &qp, &z);
        assert!((v.all - 0.25).abs() < 1e-15 && v.hard == 0.0, "{v:?}");

        z[x(4) + 3] = -0.5; // u(4) below its hard bound by 0.13
        z[x(10) + 1] = 0.1; // v(T) = 0.1 against v(T) = 0, inside the soft box
        let v = violation(&problem, &qp, &z);
        assert!((v.all - 0.25).abs() < 1e-15, "{v:?}");
        assert!((v.hard - 0.13).abs() < 1e-15, "{v:?}");

        z[x(10) + 1] = 0.2;
        assert!((violation(&problem, &qp, &z).hard - 0.2).abs() < 1e-15);
    }
}
