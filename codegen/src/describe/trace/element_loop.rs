//! The dense kernels' loops over elements: traced once with a loop variable,
//! their loads and stores go through indices and are never folded by value,
//! and every element a store reaches is marked computed for the fixed point.

use super::{Known, Sym, Tracer};
use crate::describe::ir::*;

impl Tracer {
    /// `for var in start..end` (or reversed) over elements: `f` traces the
    /// body once with the loop variable. Nothing in it is folded by value
    /// (its loads are run-time values), and its stores mark every element
    /// they reach as computed.
    pub fn element_loop(
        &mut self,
        start: Bound,
        end: Bound,
        reverse: bool,
        f: impl FnOnce(&mut Tracer, LoopId),
    ) {
        let var = LoopId(self.next_loop);
        self.next_loop += 1;
        self.elements.push((var, start, end));
        self.open();
        f(self, var);
        let body = self.close();
        self.elements.pop();
        self.push(Stmt::Loop {
            var,
            start,
            end,
            reverse,
            body,
        });
    }

    /// `array[stage][col]` through an index of loop variables: never folded.
    pub fn load_at(&mut self, array: ArrayId, stage: StageIndex, col: Col) -> Sym {
        if let Some(c) = col.as_fixed() {
            return self.load(array, stage, c);
        }
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::Load(Place { array, stage, col })));
        Sym::T(t)
    }

    /// Store through an index of loop variables; every element it reaches
    /// (for every value of the open element loops) is computed from now on.
    pub fn store_at(&mut self, array: ArrayId, stage: StageIndex, col: Col, v: Sym) {
        if let (Some(c), true) = (col.as_fixed(), self.elements.is_empty()) {
            return self.store(array, stage, c, v);
        }
        let place = Place { array, stage, col };
        self.push(Stmt::Store(place, v.atom()));
        let mut cols = Vec::new();
        let loops = self.elements.clone();
        each_value(&loops, &mut Vec::new(), &mut |env| {
            cols.push(col.eval(|var| value_in(env, var)));
        });
        let width = self.arrays[array.0].width;
        for k in self.stages_of(stage) {
            for &c in &cols {
                debug_assert!(c < width, "column within the array");
                self.written.insert((array, k, c), Known::Var);
            }
        }
        // Whatever this scope loaded of the array may have changed.
        self.frame().loads.retain(|q, _| q.array != array);
    }

    /// `consts[matrix][row][col]` through indices of loop variables.
    pub fn load_const(&mut self, matrix: ConstId, row: Col, col: Col) -> Sym {
        let t = self.fresh();
        self.push(Stmt::Let(t, Op::LoadConst { matrix, row, col }));
        Sym::T(t)
    }
}

/// The value of `var` in `env`.
fn value_in(env: &[(LoopId, usize)], var: LoopId) -> usize {
    env.iter()
        .rev()
        .find(|(v, _)| *v == var)
        .map(|&(_, x)| x)
        .expect("an index of open element loops only")
}

/// Values of the open element loops, innermost last.
type LoopValues = [(LoopId, usize)];

/// Call `f` with every combination of values of the loops `rest`.
fn each_value(
    rest: &[(LoopId, Bound, Bound)],
    env: &mut Vec<(LoopId, usize)>,
    f: &mut dyn FnMut(&LoopValues),
) {
    let Some(((var, start, end), inner)) = rest.split_first() else {
        f(env);
        return;
    };
    let (a, b) = (
        start.eval(|v| value_in(env, v)),
        end.eval(|v| value_in(env, v)),
    );
    for x in a..b {
        env.push((*var, x));
        each_value(inner, env, f);
        env.pop();
    }
}
