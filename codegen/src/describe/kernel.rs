//! Dense loop kernels: where a block is dense and large, unrolling every
//! product costs more code than it saves time (and at 24 states the C no
//! longer compiles), so the description runs it as a loop nest over
//! fixed-size arrays instead ([`crate::describe::ir::Stmt::Loop`]).
//!
//! Every kernel keeps the reference's order of operations: each output
//! element is one sum `0 + a_0 b_0 + a_1 b_1 + ...` in index order from 0
//! (the reference's `dot` folds from 0.0 the same way), accumulated in the
//! workspace, and whatever the reference adds after the sum is added after
//! it by the caller. The innermost loop runs over contiguous outputs where
//! the operands allow it, so a compiler can vectorise it without
//! reassociating a sum.

use super::ir::{ArrayId, Bound, Col, ConstId, LoopId, StageIndex};
use super::trace::{Sym, Tracer};

/// A dense matrix operand: its element `(r, c)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mat {
    /// `array[stage][base + r * row_stride + c * col_stride]`.
    Array {
        array: ArrayId,
        stage: StageIndex,
        base: usize,
        row_stride: usize,
        col_stride: usize,
    },
    /// `consts[id][r][c]` (`[c][r]` when transposed).
    Const { id: ConstId, transposed: bool },
}

/// An index of a kernel: a number or an element-loop variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ix {
    At(usize),
    Var(LoopId),
}

impl Ix {
    fn col(self, stride: usize) -> Col {
        match self {
            Ix::At(i) => Col::fixed(i * stride),
            Ix::Var(v) => Col::fixed(0).plus(v, stride),
        }
    }
}

/// `a + b` of two indices with at most two loop variables in all.
fn sum(base: usize, parts: [Col; 2]) -> Col {
    let mut out = Col::fixed(base + parts[0].base + parts[1].base);
    for p in parts {
        for (v, s) in p.vars() {
            out = out.plus(v, s);
        }
    }
    out
}

impl Mat {
    /// A row-major `? x cols` matrix at `base` of `array[stage]`.
    pub fn rows(array: ArrayId, stage: StageIndex, base: usize, cols: usize) -> Mat {
        Mat::Array {
            array,
            stage,
            base,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// A column vector at `base` of `array[stage]`.
    pub fn vector(array: ArrayId, stage: StageIndex, base: usize) -> Mat {
        Mat::Array {
            array,
            stage,
            base,
            row_stride: 1,
            col_stride: 0,
        }
    }

    /// A constant matrix of the program.
    pub fn constant(id: ConstId) -> Mat {
        Mat::Const {
            id,
            transposed: false,
        }
    }

    /// The transpose (the same elements).
    pub fn t(self) -> Mat {
        match self {
            Mat::Array {
                array,
                stage,
                base,
                row_stride,
                col_stride,
            } => Mat::Array {
                array,
                stage,
                base,
                row_stride: col_stride,
                col_stride: row_stride,
            },
            Mat::Const { id, transposed } => Mat::Const {
                id,
                transposed: !transposed,
            },
        }
    }

    fn place(self, r: Ix, c: Ix) -> (ArrayId, StageIndex, Col) {
        match self {
            Mat::Array {
                array,
                stage,
                base,
                row_stride,
                col_stride,
            } => (
                array,
                stage,
                sum(base, [r.col(row_stride), c.col(col_stride)]),
            ),
            Mat::Const { .. } => unreachable!("a constant is never stored to"),
        }
    }

    pub fn load(self, t: &mut Tracer, r: Ix, c: Ix) -> Sym {
        match self {
            Mat::Array { .. } => {
                let (array, stage, col) = self.place(r, c);
                t.load_at(array, stage, col)
            }
            Mat::Const { id, transposed } => {
                let (r, c) = if transposed { (c, r) } else { (r, c) };
                t.load_const(id, r.col(1), c.col(1))
            }
        }
    }

    pub fn store(self, t: &mut Tracer, r: Ix, c: Ix, v: Sym) {
        let (array, stage, col) = self.place(r, c);
        t.store_at(array, stage, col, v);
    }
}

fn upto(n: usize) -> (Bound, Bound) {
    (Bound::Fixed(0), Bound::Fixed(n))
}

/// `for v in 0..n`.
fn each(t: &mut Tracer, n: usize, f: impl FnOnce(&mut Tracer, Ix)) {
    let (a, b) = upto(n);
    t.element_loop(a, b, false, |t, v| f(t, Ix::Var(v)));
}

/// `for j in 0..cols`, or `for j in 0..=i` when `lower`.
fn each_col(t: &mut Tracer, i: Ix, cols: usize, lower: bool, f: impl FnOnce(&mut Tracer, Ix)) {
    let end = match (lower, i) {
        (true, Ix::Var(var)) => Bound::Var { var, offset: 1 },
        (true, Ix::At(i)) => Bound::Fixed(i + 1),
        (false, _) => Bound::Fixed(cols),
    };
    t.element_loop(Bound::Fixed(0), end, false, |t, v| f(t, Ix::Var(v)));
}

/// `f(i, j)` for every element of a `rows x cols` block (its lower
/// triangle with the diagonal when `lower`), row by row.
pub fn each_element(
    t: &mut Tracer,
    rows: usize,
    cols: usize,
    lower: bool,
    mut f: impl FnMut(&mut Tracer, Ix, Ix),
) {
    each(t, rows, |t, i| {
        each_col(t, i, cols, lower, |t, j| f(t, i, j))
    });
}

/// `out = a b` (`rows x inner` times `inner x cols`), only the lower
/// triangle of `out` when `lower`: each element summed from 0 in the order
/// of the inner index. `out` must not be `a` or `b`.
pub fn gemm(
    t: &mut Tracer,
    out: Mat,
    a: Mat,
    b: Mat,
    (rows, inner, cols): (usize, usize, usize),
    lower: bool,
) {
    if cols == 1 && !lower {
        // A matrix-vector product: out(i) += a(i, l) x(l), the loop over i
        // innermost (contiguous in out), each out(i) still summed in l order.
        each(t, rows, |t, i| out.store(t, i, Ix::At(0), Sym::ZERO));
        each(t, inner, |t, l| {
            let x = b.load(t, l, Ix::At(0));
            each(t, rows, |t, i| {
                let acc = out.load(t, i, Ix::At(0));
                let ail = a.load(t, i, l);
                let p = t.mul(ail, x);
                let s = t.add(acc, p);
                out.store(t, i, Ix::At(0), s);
            });
        });
        return;
    }
    each(t, rows, |t, i| {
        each_col(t, i, cols, lower, |t, j| out.store(t, i, j, Sym::ZERO));
        each(t, inner, |t, l| {
            let ail = a.load(t, i, l);
            each_col(t, i, cols, lower, |t, j| {
                let acc = out.load(t, i, j);
                let blj = b.load(t, l, j);
                let p = t.mul(ail, blj);
                let s = t.add(acc, p);
                out.store(t, i, j, s);
            });
        });
    });
}

/// `X <- L^-1 X` in place, `L` unit lower `n x n` (its strict lower part
/// read), `X` `n x cols`: per column, `x_i -= L_ik x_k` for k < i in order.
pub fn solve_lower(t: &mut Tracer, l: Mat, x: Mat, n: usize, cols: usize) {
    each(t, n, |t, i| {
        let Ix::Var(iv) = i else { unreachable!() };
        t.element_loop(
            Bound::Fixed(0),
            Bound::Var { var: iv, offset: 0 },
            false,
            |t, k| {
                let k = Ix::Var(k);
                let lik = l.load(t, i, k);
                each(t, cols, |t, j| {
                    let xi = x.load(t, i, j);
                    let xk = x.load(t, k, j);
                    let p = t.mul(lik, xk);
                    let s = t.sub(xi, p);
                    x.store(t, i, j, s);
                });
            },
        );
    });
}

/// `X <- L'^-1 X` in place (`L` unit lower): per column, from the last row
/// up, `x_i -= L_ki x_k` for k > i in order.
pub fn solve_upper(t: &mut Tracer, l: Mat, x: Mat, n: usize, cols: usize) {
    let (a, b) = upto(n);
    t.element_loop(a, b, true, |t, iv| {
        let i = Ix::Var(iv);
        t.element_loop(
            Bound::Var { var: iv, offset: 1 },
            Bound::Fixed(n),
            false,
            |t, k| {
                let k = Ix::Var(k);
                let lki = l.load(t, k, i);
                each(t, cols, |t, j| {
                    let xi = x.load(t, i, j);
                    let xk = x.load(t, k, j);
                    let p = t.mul(lki, xk);
                    let s = t.sub(xi, p);
                    x.store(t, i, j, s);
                });
            },
        );
    });
}
