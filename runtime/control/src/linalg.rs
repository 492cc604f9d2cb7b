//! Fixed-size dense matrix helpers (row-major `[[f64; C]; R]`), no allocation.

/// Square matrix type.
pub type Mat<const N: usize> = [[f64; N]; N];

pub fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

pub fn mat_mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik != 0.0 {
                for j in 0..N {
                    c[i][j] += aik * b[k][j];
                }
            }
        }
    }
    c
}

/// `A x` for a rectangular `R x C` matrix.
pub fn mat_vec<const R: usize, const C: usize>(a: &[[f64; C]; R], x: &[f64; C]) -> [f64; R] {
    let mut y = [0.0; R];
    for (yi, row) in y.iter_mut().zip(a) {
        *yi = row.iter().zip(x).map(|(aij, xj)| aij * xj).sum();
    }
    y
}

/// `A' x` for a rectangular `R x C` matrix.
pub fn mat_t_vec<const R: usize, const C: usize>(a: &[[f64; C]; R], x: &[f64; R]) -> [f64; C] {
    let mut y = [0.0; C];
    for (row, xi) in a.iter().zip(x) {
        for (yj, aij) in y.iter_mut().zip(row) {
            *yj += aij * xi;
        }
    }
    y
}

fn norm_1<const N: usize>(a: &Mat<N>) -> f64 {
    (0..N)
        .map(|j| (0..N).map(|i| a[i][j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Matrix exponential by scaling and squaring with a Taylor series; ample for
/// the small, well-scaled matrices of a discretisation (`|M| dt` of order 1).
pub fn expm<const N: usize>(m: &Mat<N>) -> Mat<N> {
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm_1(m) * scale > 0.25 && squarings < 60 {
        scale *= 0.5;
        squarings += 1;
    }
    let mut ms = *m;
    for row in ms.iter_mut() {
        for v in row.iter_mut() {
            *v *= scale;
        }
    }
    let mut result = identity::<N>();
    let mut term = identity::<N>();
    for k in 1..=18 {
        term = mat_mul(&term, &ms);
        let inv = 1.0 / k as f64;
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v *= inv;
            }
        }
        for i in 0..N {
            for j in 0..N {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = mat_mul(&result, &result);
    }
    result
}
