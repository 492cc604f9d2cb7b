//! Places: every element read or written lies inside its array, parameter
//! or constant matrix for every stage and index value it takes, and every
//! number is finite.

use super::BodyCheck;
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

impl BodyCheck<'_> {
    pub(super) fn atom(&self, a: Atom) -> Result<(), Invalid> {
        match a {
            Atom::Num(x) if !x.is_finite() => self.fail(format!("the constant {x} is not finite")),
            _ => Ok(()),
        }
    }

    /// The stages `s` takes, as the first and last one.
    fn stages(&self, s: StageIndex) -> Result<(isize, isize), Invalid> {
        match s {
            StageIndex::Fixed(k) => Ok((k as isize, k as isize)),
            StageIndex::Loop { var, offset } => match self.innermost_stage_loop() {
                Some((v, first, last)) if v == var => {
                    Ok((first as isize + offset, last as isize + offset))
                }
                _ => self.fail(format!(
                    "stage index k{} + {offset} does not name the innermost stage loop",
                    var.0
                )),
            },
        }
    }

    /// The largest value `c` takes inside the open element loops.
    fn max_col(&self, c: Col) -> Result<usize, Invalid> {
        c.vars().try_fold(
            c.base,
            |acc, (v, stride)| Ok(acc + stride * self.max_of(v)?),
        )
    }

    pub(super) fn constant(&self, matrix: ConstId, row: Col, col: Col) -> Result<(), Invalid> {
        let Some(m) = self.p.consts.get(matrix.0) else {
            return self.fail(format!("constant matrix {} does not exist", matrix.0));
        };
        let (r, c) = (self.max_col(row)?, self.max_col(col)?);
        let width = m.rows.first().map_or(0, Vec::len);
        if r >= m.rows.len() || c >= width {
            return self.fail(format!(
                "`{}[{r}][{c}]` is outside its {} x {width}",
                m.name,
                m.rows.len()
            ));
        }
        Ok(())
    }

    pub(super) fn place(&self, pl: &Place) -> Result<(), Invalid> {
        let Some(a) = self.p.arrays.get(pl.array.0) else {
            return self.fail(format!("array {} does not exist", pl.array.0));
        };
        let (first, last) = self.stages(pl.stage)?;
        let col = self.max_col(pl.col)?;
        if first < 0 || last >= a.stages as isize || col >= a.width {
            return self.fail(format!(
                "`{}[{first}..={last}][{col}]` is outside its {} x {}",
                a.name, a.stages, a.width
            ));
        }
        Ok(())
    }

    pub(super) fn param(&self, pp: &ParamPlace) -> Result<(), Invalid> {
        let Some(par) = self.p.params.get(pp.param.0) else {
            return self.fail(format!("parameter {} does not exist", pp.param.0));
        };
        let inside = match (&par.shape, pp.stage) {
            (ParamShape::Staged { stages, .. }, Some(s)) => {
                let (first, last) = self.stages(s)?;
                first >= 0 && last < *stages as isize
            }
            (ParamShape::Staged { .. }, None) | (_, Some(_)) => false,
            _ => true,
        };
        if !inside || pp.col >= par.shape.inner_len() {
            return self.fail(format!(
                "parameter `{}` read outside its shape ({:?}, column {})",
                par.name, pp.stage, pp.col
            ));
        }
        Ok(())
    }

    pub(super) fn scalar(&self, s: ScalarId) -> Result<(), Invalid> {
        if s.0 >= self.p.scalars.len() {
            return self.fail(format!("scalar {} does not exist", s.0));
        }
        Ok(())
    }
}
