//! Dense loop kernels: where a block is dense and large, unrolling every
//! product costs more code than it saves time (and at 24 states the C no
//! longer compiles), so the description runs it as a loop nest over
//! fixed-size arrays instead ([`crate::describe::ir::Stmt::Loop`]).
//!
//! Every kernel keeps the reference's order of operations: each output
//! element is one sum `0 + a_0 b_0 + a_1 b_1 + ...` in index order from 0
//! (the reference's `dot` folds from 0.0 the same way), and whatever the
//! reference adds after the sum is added after it by the caller.
//!
//! The kernels are register-blocked: a tile of outputs ([`GEMM_TILE`] of a
//! product, [`MATVEC_TILE`] rows of a matrix-vector product, [`SOLVE_TILE`]
//! columns of a triangular solve) is summed in accumulators
//! ([`crate::describe::ir::Stmt::Acc`], locals of the emitted code, so
//! registers) over the whole inner index and stored once, instead of a load
//! and a store of the workspace per multiply-add. Each element still gets
//! the same terms in the same order from the same start, so the tiles
//! change no bit; indices that do not fill a tile go in one smaller tile
//! at the edge.

use super::ir::{AccId, ArrayId, Bound, Col, ConstId, LoopId, StageIndex};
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

/// An index of a kernel: a number, an element-loop variable, or index
/// `offset` of tile `var` of a loop over tiles of `step` indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ix {
    At(usize),
    Var(LoopId),
    Tile {
        var: LoopId,
        step: usize,
        offset: usize,
    },
}

impl Ix {
    fn col(self, stride: usize) -> Col {
        match self {
            Ix::At(i) => Col::fixed(i * stride),
            Ix::Var(v) => Col::fixed(0).plus(v, stride),
            Ix::Tile { var, step, offset } => Col::fixed(offset * stride).plus(var, step * stride),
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
        (true, Ix::Tile { .. }) => unreachable!("each_element's rows are one loop, not tiles"),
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

/// Outputs of a matrix-matrix product summed at once: rows x columns of
/// accumulators (a lower-triangle product uses square tiles of the rows).
pub const GEMM_TILE: (usize, usize) = (4, 4);
/// Rows of a matrix-vector product summed at once.
pub const MATVEC_TILE: usize = 4;
/// Columns of a triangular solve's right-hand side updated at once.
pub const SOLVE_TILE: usize = 4;

/// A tile along one dimension: its first index is `step * block`.
#[derive(Debug, Clone, Copy)]
enum Block {
    At(usize),
    Var(LoopId),
}

impl Block {
    /// Indices `offset` for `offset` in `0..len` of this block of tiles of `step`.
    fn indices(self, step: usize, len: usize) -> Vec<Ix> {
        (0..len)
            .map(|offset| match self {
                Block::At(b) => Ix::At(b * step + offset),
                Block::Var(var) => Ix::Tile { var, step, offset },
            })
            .collect()
    }
}

/// `f(block)` for the blocks `0..count`: a loop over them, or the number
/// when there is one.
fn each_block(t: &mut Tracer, count: usize, f: impl FnOnce(&mut Tracer, Block)) {
    match count {
        0 => {}
        1 => f(t, Block::At(0)),
        n => t.element_loop(Bound::Fixed(0), Bound::Fixed(n), false, |t, v| {
            f(t, Block::Var(v))
        }),
    }
}

/// `f(block)` for the blocks before `end` (the tiles left of a diagonal one).
fn each_block_before(t: &mut Tracer, end: Block, f: impl FnOnce(&mut Tracer, Block)) {
    match end {
        Block::At(n) => each_block(t, n, f),
        Block::Var(var) => t.element_loop(
            Bound::Fixed(0),
            Bound::Var { var, offset: 0 },
            false,
            |t, v| f(t, Block::Var(v)),
        ),
    }
}

/// `f(indices)` for `0..n` in tiles of `step`: the whole tiles (in a loop),
/// then the `n % step` left over as one smaller tile.
fn each_tile(t: &mut Tracer, n: usize, step: usize, mut f: impl FnMut(&mut Tracer, Vec<Ix>)) {
    each_block(t, n / step, |t, b| f(t, b.indices(step, step)));
    let rest = n % step;
    if rest > 0 {
        f(t, Block::At(n / step).indices(step, rest));
    }
}

/// `out(i, j) = sum_l a(i, l) b(l, j)` for the rows `is` and columns `js`
/// of one tile (only `j <= i` of it, a diagonal tile, when `diagonal`):
/// each in its accumulator from 0 in the order of `l`, then stored once.
fn product_tile(
    t: &mut Tracer,
    (out, a, b): (Mat, Mat, Mat),
    is: &[Ix],
    js: &[Ix],
    inner: usize,
    diagonal: bool,
) {
    let pairs: Vec<(usize, usize)> = (0..is.len())
        .flat_map(|r| {
            (0..js.len())
                .filter(move |&c| !diagonal || c <= r)
                .map(move |c| (r, c))
        })
        .collect();
    let accs: Vec<AccId> = pairs.iter().map(|_| t.accumulator(Sym::ZERO)).collect();
    each(t, inner, |t, l| {
        let av: Vec<Sym> = is.iter().map(|&i| a.load(t, i, l)).collect();
        let bv: Vec<Sym> = js.iter().map(|&j| b.load(t, l, j)).collect();
        for (&(r, c), &acc) in pairs.iter().zip(&accs) {
            let p = t.mul(av[r], bv[c]);
            t.accumulate(acc, false, p);
        }
    });
    for (&(r, c), &acc) in pairs.iter().zip(&accs) {
        let v = t.read_acc(acc);
        out.store(t, is[r], js[c], v);
    }
}

/// `out = a b` (`rows x inner` times `inner x cols`), only the lower
/// triangle of `out` when `lower`: each element summed from 0 in the order
/// of the inner index, a tile of them at a time. `out` must not be `a` or `b`.
pub fn gemm(
    t: &mut Tracer,
    out: Mat,
    a: Mat,
    b: Mat,
    (rows, inner, cols): (usize, usize, usize),
    lower: bool,
) {
    if inner == 0 {
        each_element(t, rows, cols, lower, |t, i, j| {
            out.store(t, i, j, Sym::ZERO)
        });
        return;
    }
    let mats = (out, a, b);
    if lower {
        // Square tiles: the whole ones left of the diagonal, then the
        // diagonal tile's lower triangle.
        let step = GEMM_TILE.0;
        let row_block = |t: &mut Tracer, rb: Block, len: usize| {
            let is = rb.indices(step, len);
            each_block_before(t, rb, |t, cb| {
                let js = cb.indices(step, step);
                product_tile(t, mats, &is, &js, inner, false);
            });
            product_tile(t, mats, &is, &is, inner, true);
        };
        each_block(t, rows / step, |t, rb| row_block(t, rb, step));
        let rest = rows % step;
        if rest > 0 {
            row_block(t, Block::At(rows / step), rest);
        }
        return;
    }
    let (tr, tc) = if cols == 1 {
        (MATVEC_TILE, 1)
    } else {
        GEMM_TILE
    };
    each_tile(t, rows, tr, |t, is| {
        each_tile(t, cols, tc, |t, js| {
            product_tile(t, mats, &is, &js, inner, false)
        });
    });
}

/// `x(i, j) -= l(i, k) x(k, j)` for `k` in `ks` (a loop `f` opens), in
/// order, for the columns `js` of row `i`: in accumulators from `x(i, j)`.
fn solve_row(
    t: &mut Tracer,
    (l, x): (Mat, Mat),
    i: Ix,
    js: &[Ix],
    ks: impl FnOnce(&mut Tracer, &mut dyn FnMut(&mut Tracer, Ix)),
) {
    let accs: Vec<AccId> = js
        .iter()
        .map(|&j| {
            let v = x.load(t, i, j);
            t.accumulator(v)
        })
        .collect();
    ks(t, &mut |t, k| {
        let lik = l.load(t, i, k);
        for (&j, &acc) in js.iter().zip(&accs) {
            let xk = x.load(t, k, j);
            let p = t.mul(lik, xk);
            t.accumulate(acc, true, p);
        }
    });
    for (&j, &acc) in js.iter().zip(&accs) {
        let v = t.read_acc(acc);
        x.store(t, i, j, v);
    }
}

/// `X <- L^-1 X` in place, `L` unit lower `n x n` (its strict lower part
/// read), `X` `n x cols`: per column, `x_i -= L_ik x_k` for k < i in order.
pub fn solve_lower(t: &mut Tracer, l: Mat, x: Mat, n: usize, cols: usize) {
    each(t, n, |t, i| {
        let Ix::Var(iv) = i else { unreachable!() };
        each_tile(t, cols, SOLVE_TILE, |t, js| {
            solve_row(t, (l, x), i, &js, |t, f| {
                t.element_loop(
                    Bound::Fixed(0),
                    Bound::Var { var: iv, offset: 0 },
                    false,
                    |t, k| f(t, Ix::Var(k)),
                );
            });
        });
    });
}

/// `X <- L'^-1 X` in place (`L` unit lower): per column, from the last row
/// up, `x_i -= L_ki x_k` for k > i in order.
pub fn solve_upper(t: &mut Tracer, l: Mat, x: Mat, n: usize, cols: usize) {
    let (a, b) = upto(n);
    t.element_loop(a, b, true, |t, iv| {
        let i = Ix::Var(iv);
        each_tile(t, cols, SOLVE_TILE, |t, js| {
            solve_row(t, (l.t(), x), i, &js, |t, f| {
                t.element_loop(
                    Bound::Var { var: iv, offset: 1 },
                    Bound::Fixed(n),
                    false,
                    |t, k| f(t, Ix::Var(k)),
                );
            });
        });
    });
}
