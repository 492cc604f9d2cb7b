//! The model and the weights a plan draws: continuous and discrete
//! dynamics with bounded growth, output rows, diagonal and full weights,
//! solver settings, and the reachability matrix the terminal rows are checked on.

use fastmpc_codegen::spec::model::zero_order_hold;
use fastmpc_codegen::spec::problem::DiscreteModel;
use nalgebra::{DMatrix, DVector};
use rand::Rng;

use super::*;

pub(super) fn shuffle<T>(rng: &mut impl Rng, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.random_range(0..=i));
    }
}

/// A continuous model: a chain of integrators with a random last row (the
/// issue's example), a random sparse matrix, or a diagonal one.
pub(super) fn continuous_model(
    rng: &mut impl Rng,
    n: usize,
    m: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = match rng.random_range(0..3) {
        0 => DMatrix::from_fn(n, n, |i, j| {
            if j == i + 1 {
                1.0
            } else if i == n - 1 {
                uniform(rng, -2.0, 0.5)
            } else {
                0.0
            }
        }),
        1 => DMatrix::from_fn(n, n, |_, _| {
            if rng.random_bool(0.4) {
                uniform(rng, -2.0, 2.0)
            } else {
                0.0
            }
        }),
        _ => DMatrix::from_fn(
            n,
            n,
            |i, j| {
                if i == j { uniform(rng, -3.0, 0.5) } else { 0.0 }
            },
        ),
    };
    (a, input_matrix(rng, n, m, 2.0))
}

/// A discrete model: a scaled identity with random couplings, or a random
/// matrix scaled to a 1-norm (a bound on its spectral radius) of 0.5 to 1.05.
pub(super) fn discrete_model(
    rng: &mut impl Rng,
    n: usize,
    m: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = if rng.random_bool(0.5) {
        let d = uniform(rng, 0.5, 1.02);
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                d
            } else if rng.random_bool(0.4) {
                uniform(rng, -0.3, 0.3)
            } else {
                0.0
            }
        })
    } else {
        let raw = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..=1.0));
        let norm = induced_one_norm(&raw).max(1e-3);
        let radius = rng.random_range(0.5..=1.05);
        raw.map(|x| nice(x * radius / norm))
    };
    (a, input_matrix(rng, n, m, 1.0))
}

/// B with about half its entries non-zero and every column non-zero.
pub(super) fn input_matrix(rng: &mut impl Rng, n: usize, m: usize, size: f64) -> DMatrix<f64> {
    let mut b = DMatrix::from_fn(n, m, |_, _| {
        if rng.random_bool(0.5) {
            uniform(rng, -size, size)
        } else {
            0.0
        }
    });
    for j in 0..m {
        if b.column(j).iter().all(|&x| x == 0.0) {
            let i = rng.random_range(0..n);
            b[(i, j)] = uniform(rng, 0.1, size);
        }
    }
    b
}

/// Output rows of one axis: 1 to 3, each with a non-zero entry.
pub(super) fn output_rows(rng: &mut impl Rng, n: usize) -> DMatrix<f64> {
    let p = rng.random_range(1..=n.min(3));
    let mut c = DMatrix::from_fn(p, n, |_, _| {
        if rng.random_bool(0.3) {
            uniform(rng, -1.0, 1.0)
        } else {
            0.0
        }
    });
    for i in 0..p {
        if c.row(i).iter().all(|&x| x == 0.0) {
            c[(i, i.min(n - 1))] = 1.0;
        }
    }
    c
}

/// Damp the model until `||A^T||_1 <= 1e3` (continuous: shift A by -0.3 I;
/// discrete: scale A by 0.9), so that the states stay moderate over the horizon.
pub(super) fn bounded_growth(
    mut a: DMatrix<f64>,
    b: DMatrix<f64>,
    dt: Option<f64>,
    horizon: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    for _ in 0..100 {
        let ad = match dt {
            Some(dt) => zero_order_hold(&a, &b, dt).0,
            None => a.clone(),
        };
        let mut power = DMatrix::identity(n, n);
        for _ in 0..horizon {
            power = &power * &ad;
        }
        if induced_one_norm(&power) <= 1e3 {
            break;
        }
        a = match dt {
            Some(_) => a.map_with_location(|i, j, x| if i == j { nice(x - 0.3) } else { x }),
            None => a.map(|x| nice(0.9 * x)),
        };
    }
    (a, b)
}

pub(super) fn induced_one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Q or Qf of one axis: a diagonal with zeros on about a third of the
/// states, or a full `L L' + D` (L of random rank, D with zeros). The free
/// state of [`Edge::UnweightedFreeState`] gets a zero row and column.
pub(super) fn state_weight(rng: &mut impl Rng, n: usize, free: Option<usize>) -> Weight {
    if rng.random_bool(0.65) {
        Weight::Diagonal(
            (0..n)
                .map(|i| {
                    if free == Some(i) || rng.random_bool(0.3) {
                        0.0
                    } else {
                        uniform(rng, 0.01, 5.0)
                    }
                })
                .collect(),
        )
    } else {
        let rank = rng.random_range(1..=n);
        let l = DMatrix::from_fn(n, rank, |i, _| {
            if free == Some(i) {
                0.0
            } else {
                uniform(rng, -1.0, 1.0)
            }
        });
        let d: Vec<f64> = (0..n)
            .map(|i| {
                if free == Some(i) || rng.random_bool(0.5) {
                    0.0
                } else {
                    uniform(rng, 0.01, 2.0)
                }
            })
            .collect();
        Weight::Full(gram(&l, &d))
    }
}

/// `Q + v v'` as a full matrix (v zero on the free state).
pub(super) fn q_plus_rank_one(rng: &mut impl Rng, q: &Weight, free: Option<usize>) -> Weight {
    let n = match q {
        Weight::Diagonal(d) => d.len(),
        Weight::Full(m) => m.nrows(),
    };
    let v = DMatrix::from_fn(n, 1, |i, _| {
        if free == Some(i) {
            0.0
        } else {
            uniform(rng, -0.5, 0.5)
        }
    });
    let base = match q {
        Weight::Diagonal(d) => DMatrix::from_diagonal(&DVector::from_column_slice(d)),
        Weight::Full(m) => m.clone(),
    };
    let mut out = gram(&v, &vec![0.0; n]);
    out += base;
    Weight::Full(out)
}

/// R of one axis: a positive diagonal, or `L L' + D` with `D > 0`.
pub(super) fn input_weight(rng: &mut impl Rng, m: usize) -> Weight {
    if m == 1 || rng.random_bool(0.7) {
        Weight::Diagonal((0..m).map(|_| uniform(rng, 0.05, 3.0)).collect())
    } else {
        let l = DMatrix::from_fn(m, m, |_, _| uniform(rng, -1.0, 1.0));
        let d: Vec<f64> = (0..m).map(|_| uniform(rng, 0.05, 1.0)).collect();
        Weight::Full(gram(&l, &d))
    }
}

/// `L L' + diag(d)`, exactly symmetric (each entry is one sum in one order).
pub(super) fn gram(l: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    let n = l.nrows();
    let mut g = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let mut s = if i == j { d[i] } else { 0.0 };
            for k in 0..l.ncols() {
                s += l[(i, k)] * l[(j, k)];
            }
            g[(i, j)] = s;
            g[(j, i)] = s;
        }
    }
    g
}

pub(super) fn solver_settings(rng: &mut impl Rng, options: &SpecOptions) -> SolverPlan {
    let mut key = |p: f64| rng.random_bool(p);
    let (iterations, kappa, alpha, beta, backtracks, warm) =
        (key(0.8), key(0.8), key(0.5), key(0.5), key(0.5), key(0.5));
    SolverPlan {
        iterations: iterations.then(|| {
            if rng.random_bool(0.1) {
                100
            } else {
                rng.random_range(1..=30)
            }
        }),
        kappa: kappa.then(|| log_uniform(rng, -4.0, -0.5)),
        alpha: alpha.then(|| uniform(rng, 0.001, 0.49)),
        beta: beta.then(|| uniform(rng, 0.3, 0.97)),
        max_backtracks: backtracks.then(|| rng.random_range(1..=60)),
        warm_start: warm.then(|| rng.random_bool(0.7)),
        factorization: options.factorization.clone(),
    }
}

/// Rows of the reachability matrix `[A^(T-1) B ... A B B]`: row i is how
/// the inputs move x_i(T).
pub(super) fn reachability(model: &DiscreteModel, horizon: usize) -> DMatrix<f64> {
    let (n, m) = (model.a.nrows(), model.b.ncols());
    let mut reach = DMatrix::zeros(n, horizon * m);
    let mut block = model.b.clone();
    for k in (0..horizon).rev() {
        reach.view_mut((0, k * m), (n, m)).copy_from(&block);
        block = &model.a * block;
    }
    reach
}
