//! The program's tables: arrays, parameters and constants non-empty,
//! rectangular and finite, and the layout naming what exists.

use std::collections::HashSet;

use super::invalid;
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

impl Program {
    pub(super) fn check_sizes(&self) -> Result<(), Invalid> {
        for a in &self.arrays {
            if a.stages == 0 || a.width == 0 {
                return invalid(format!("array `{}` is empty", a.name));
            }
        }
        for par in &self.params {
            let empty = match &par.shape {
                ParamShape::Scalar => false,
                ParamShape::Vector(n) => *n == 0,
                ParamShape::Staged { stages, dims } => *stages == 0 || dims.contains(&0),
            };
            if empty {
                return invalid(format!("parameter `{}` has an empty dimension", par.name));
            }
        }
        for c in &self.consts {
            let cols = c.rows.first().map_or(0, Vec::len);
            if cols == 0 || c.rows.iter().any(|r| r.len() != cols) {
                return invalid(format!("constant `{}` is empty or not rectangular", c.name));
            }
            if c.rows.iter().flatten().any(|x| !x.is_finite()) {
                return invalid(format!("constant `{}` is not finite", c.name));
            }
        }
        match self.consts.iter().find(|c| c.name == "TARGET_MATRIX") {
            Some(c) if c.rows.len() == self.nx && c.rows[0].len() == self.nx + self.ny => {}
            _ => return invalid("TARGET_MATRIX is missing or not NX x (NX + NY)".into()),
        }
        if !(self.kappa.is_finite() && self.gap_bound.is_finite()) {
            return invalid("kappa or the gap bound is not finite".into());
        }
        Ok(())
    }

    pub(super) fn check_layout(&self) -> Result<(), Invalid> {
        let l = &self.layout;
        for a in [Some(l.x), Some(l.du), Some(l.nu), l.nu_terminal, l.slack]
            .into_iter()
            .flatten()
        {
            if a.0 >= self.arrays.len() {
                return invalid(format!(
                    "the layout names array {} of {}",
                    a.0,
                    self.arrays.len()
                ));
            }
        }
        for s in [
            l.status_primal,
            l.status_dual,
            l.status_start,
            l.status_capped,
            l.status_finite,
            l.status_factored,
            l.status_code,
            l.status_iterations,
            l.params_ok,
        ]
        .into_iter()
        .chain(l.warm)
        {
            if s.0 >= self.scalars.len() {
                return invalid(format!(
                    "the layout names scalar {} of {}",
                    s.0,
                    self.scalars.len()
                ));
            }
        }
        let functions = [l.solve, l.check, l.start, l.iterate, l.finish];
        if functions.iter().any(|f| f.0 >= self.functions.len()) {
            return invalid("the layout names a function that does not exist".into());
        }
        if functions.iter().collect::<HashSet<_>>().len() != functions.len() {
            return invalid(
                "solve, check, start, iterate and finish are not five functions".into(),
            );
        }
        if l.soft_rows.len() != self.horizon + 1 {
            return invalid(format!(
                "{} soft-row counts for stages 0..={}",
                l.soft_rows.len(),
                self.horizon
            ));
        }
        let width = l.slack.map_or(0, |a| self.arrays[a.0].width);
        if l.soft_rows.iter().any(|&n| n > width) {
            return invalid("more soft rows at a stage than the slack array holds".into());
        }
        Ok(())
    }
}
