//! Loads and stores of workspace elements, scalars and parameters: a load of
//! an element the fixed point knows to be 0 (or, in a scratch array, always
//! one number) is that number, a store of 0 where nothing non-zero can be is
//! dropped, and a scope reuses what it loaded until something may change it.

use super::fold::Key;
use super::{Known, Sym, Tracer};
use crate::describe::ir::*;

impl Tracer {
    pub(super) fn stages_of(&self, s: StageIndex) -> std::ops::Range<usize> {
        match s {
            StageIndex::Fixed(k) => k..k + 1,
            StageIndex::Loop { var, offset } => {
                let (a, b) = self.loops[&var];
                (a as isize + offset) as usize..(b as isize + offset) as usize
            }
        }
    }

    /// Load `array[stage][col]`: the number 0 when nothing writes a non-zero
    /// there, the number c when a scratch element is always written with c.
    pub fn load(&mut self, array: ArrayId, stage: StageIndex, col: usize) -> Sym {
        let place = Place {
            array,
            stage,
            col: Col::fixed(col),
        };
        if let Some(&s) = self.frame().loads.get(&place) {
            return s;
        }
        let mut same: Option<Known> = None;
        let mut uniform = true;
        for k in self.stages_of(stage) {
            // Never written: the workspace starts zeroed.
            let kn = self
                .known
                .get(&(array, k, col))
                .copied()
                .unwrap_or(Known::Const(0));
            match same {
                None => same = Some(kn),
                Some(s) if s != kn => uniform = false,
                _ => {}
            }
        }
        if uniform {
            match same {
                Some(Known::Const(0)) => return Sym::ZERO,
                Some(Known::Const(bits)) if self.scratch.contains(&array) => {
                    return Sym::C(f64::from_bits(bits));
                }
                _ => {}
            }
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::Load(place)));
        self.frame().loads.insert(place, Sym::T(t));
        Sym::T(t)
    }

    /// Store into `array[stage][col]`. A zero is only written where a non-zero
    /// may have been before (the workspace starts zeroed).
    pub fn store(&mut self, array: ArrayId, stage: StageIndex, col: usize, v: Sym) {
        debug_assert!(col < self.arrays[array.0].width, "column within the array");
        let place = Place {
            array,
            stage,
            col: Col::fixed(col),
        };
        let stages = self.stages_of(stage);
        let may_be_nonzero = stages.clone().any(|k| {
            !matches!(
                self.known.get(&(array, k, col)),
                None | Some(Known::Const(0))
            )
        });
        if !v.is_zero() || may_be_nonzero {
            self.push(Stmt::Store(place, v.atom()));
        }
        for k in stages {
            let e = (array, k, col);
            let kn = match self.written.get(&e) {
                Some(&prev) => prev.merge(Known::of(v)),
                None => Known::of(v),
            };
            self.written.insert(e, kn);
        }
        // A fixed stage and a loop stage of the same element may be one place.
        let may_alias = |q: &Place| {
            q.array == array
                && q.col == place.col
                && matches!(
                    (q.stage, stage),
                    (StageIndex::Fixed(_), StageIndex::Loop { .. })
                        | (StageIndex::Loop { .. }, StageIndex::Fixed(_))
                )
        };
        self.frame().loads.retain(|q, _| !may_alias(q));
        self.frame().loads.insert(place, v);
    }

    pub fn load_param(&mut self, param: ParamId, stage: Option<StageIndex>, col: usize) -> Sym {
        let pp = ParamPlace { param, stage, col };
        self.emit(Key::Param(pp), Op::LoadParam(pp))
    }

    pub fn load_scalar(&mut self, s: ScalarId) -> Sym {
        if let Some(&t) = self.frame().scalars.get(&s) {
            return Sym::T(t);
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadScalar(s)));
        self.frame().scalars.insert(s, t);
        Sym::T(t)
    }

    pub fn set_scalar(&mut self, s: ScalarId, v: Sym) {
        // Writing back the value just read is no change.
        if let (Some(&t), Sym::T(vt)) = (self.frame().scalars.get(&s), v)
            && t == vt
        {
            return;
        }
        self.push(Stmt::SetScalar(s, v.atom()));
        self.frame().scalars.remove(&s);
    }
}
