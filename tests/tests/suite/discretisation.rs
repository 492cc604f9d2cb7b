//! The shipped models discretise to the right numbers: the AR.Drone axis to
//! the paper's eq. 13-14 as printed, the planar model to two copies of it on
//! the block diagonal, and the masses to an independent matrix exponential
//! (a Taylor series with scaling and squaring written here) that is also
//! symplectic, as the exact flow of an undamped spring system must be.

use fastmpc_codegen::Problem;
use fastmpc_codegen::spec::{load, parse};
use nalgebra::DMatrix;

fn shipped(model: &str) -> Problem {
    let path = format!(
        "{}/../generated/models/{model}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Paper eq. 13 (docs/method.md section 6), states (p, v, a, u), as printed.
const PAPER_A: [[f64; 4]; 4] = [
    [1.0, 0.0499, 0.0011, 0.0007],
    [0.0, 0.9967, 0.0434, 0.0390],
    [0.0, -0.1241, 0.7485, 1.4894],
    [0.0, 0.0, 0.0, 1.0],
];
/// Paper eq. 14, decision du.
const PAPER_B: [f64; 4] = [0.0007, 0.0390, 1.4894, 1.0];

/// Half a unit in the last printed digit.
const PRINTED: f64 = 5e-5;

#[test]
fn ardrone_axis_is_the_papers_eq_13_14() {
    let p = shipped("ardrone_axis");
    assert_eq!((p.nx(), p.nu()), (4, 1));
    for (i, row) in PAPER_A.iter().enumerate() {
        for (j, &printed) in row.iter().enumerate() {
            let got = p.model.a[(i, j)];
            assert!(
                (got - printed).abs() <= PRINTED,
                "A[{i}][{j}] = {got:.6}, the paper prints {printed}"
            );
        }
    }
    for (i, &printed) in PAPER_B.iter().enumerate() {
        let got = p.model.b[(i, 0)];
        assert!(
            (got - printed).abs() <= PRINTED,
            "B[{i}] = {got:.6}, the paper prints {printed}"
        );
    }
    // Position is the output; the applied input is the state `u`, the decision `du`.
    assert_eq!(
        p.model.c,
        DMatrix::from_row_slice(1, 4, &[1.0, 0.0, 0.0, 0.0])
    );
    assert_eq!(p.state_names, ["p", "v", "a", "u"]);
    assert_eq!(p.input_names, ["du"]);
}

#[test]
fn ardrone_planar_is_two_axes_on_the_block_diagonal() {
    let axis = shipped("ardrone_axis");
    let planar = shipped("ardrone_planar");
    assert_eq!((planar.nx(), planar.nu(), planar.axes), (8, 2, 2));
    let (n, m) = (axis.nx(), axis.nu());
    for (big, small, cols) in [
        (&planar.model.a, &axis.model.a, n),
        (&planar.model.b, &axis.model.b, m),
        (&planar.model.c, &axis.model.c, n),
        (&planar.q, &axis.q, n),
        (&planar.r, &axis.r, m),
        (&planar.qf, &axis.qf, n),
    ] {
        let rows = small.nrows();
        assert_eq!(big.shape(), (2 * rows, 2 * cols));
        for (block_row, block_col) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let block = big.view((block_row * rows, block_col * cols), (rows, cols));
            if block_row == block_col {
                assert_eq!(block, *small, "diagonal block {block_row}");
            } else {
                assert!(block.iter().all(|&x| x == 0.0), "off-diagonal block");
            }
        }
    }
    assert_eq!(
        planar.state_names,
        ["p_x", "v_x", "a_x", "u_x", "p_y", "v_y", "a_y", "u_y"]
    );
    assert_eq!(planar.input_names, ["du_x", "du_y"]);
}

/// `exp(m)` by a Taylor series on `m / 2^s` with `||m / 2^s|| <= 1/2`, then
/// `s` squarings: independent of the Padé approximant nalgebra uses.
fn taylor_exp(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm: f64 = m.iter().map(|x| x.abs()).sum();
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = m / 2f64.powi(s);
    let n = m.nrows();
    let mut sum = DMatrix::identity(n, n);
    let mut term = DMatrix::identity(n, n);
    for k in 1..=30 {
        term = &term * &scaled / k as f64;
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

/// Six unit masses between two walls, unit springs (docs/method.md section 7):
/// x = (p1..p6, v1..v6), actuator j pushes masses 2j and 2j+1 apart.
fn masses_continuous() -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(12, 12);
    for i in 0..6 {
        a[(i, 6 + i)] = 1.0;
        a[(6 + i, i)] = -2.0;
        if i > 0 {
            a[(6 + i, i - 1)] = 1.0;
        }
        if i < 5 {
            a[(6 + i, i + 1)] = 1.0;
        }
    }
    let mut b = DMatrix::zeros(12, 3);
    for j in 0..3 {
        b[(6 + 2 * j, j)] = 1.0;
        b[(6 + 2 * j + 1, j)] = -1.0;
    }
    (a, b)
}

#[test]
fn masses_match_an_independent_matrix_exponential() {
    let p = shipped("masses");
    let dt = 0.5;
    let (a, b) = masses_continuous();
    let mut big = DMatrix::zeros(15, 15);
    big.view_mut((0, 0), (12, 12)).copy_from(&(&a * dt));
    big.view_mut((0, 12), (12, 3)).copy_from(&(&b * dt));
    let e = taylor_exp(&big);
    let (ad, bd) = (e.view((0, 0), (12, 12)), e.view((0, 12), (12, 3)));
    let worst_a = (&p.model.a - ad).abs().max();
    let worst_b = (&p.model.b - bd).abs().max();
    assert!(worst_a <= 1e-12, "A differs by {worst_a:e}");
    assert!(worst_b <= 1e-12, "B differs by {worst_b:e}");
}

#[test]
fn masses_flow_is_symplectic() {
    // x' = [0 I; K 0] x with K symmetric is Hamiltonian, so its exact flow
    // Ad satisfies Ad' J Ad = J and det Ad = 1 (no damping, energy kept).
    let p = shipped("masses");
    let ad = &p.model.a;
    let mut j = DMatrix::zeros(12, 12);
    j.view_mut((0, 6), (6, 6)).fill_with_identity();
    j.view_mut((6, 0), (6, 6))
        .copy_from(&-DMatrix::<f64>::identity(6, 6));
    let defect = (ad.transpose() * &j * ad - &j).abs().max();
    assert!(defect <= 1e-12, "Ad' J Ad - J = {defect:e}");
    let det = ad.determinant();
    assert!((det - 1.0).abs() <= 1e-12, "det Ad = {det}");
}

#[test]
fn double_integrator_has_the_closed_form_hold() {
    // x = (p, v), p' = v, v' = u: Ad = [1 h; 0 1], Bd = [h^2/2; h].
    let h = 0.1;
    let text = format!(
        "name = \"di\"\nhorizon = 5\n[model]\nkind = \"continuous\"\ndt = {h}\n\
         a = [[0, 1], [0, 0]]\nb = [[0], [1]]\n[cost]\nq = [1, 1]\nr = [1]\n"
    );
    let p = parse(&text, "di.toml").unwrap_or_else(|e| panic!("{e}"));
    let want_a = DMatrix::from_row_slice(2, 2, &[1.0, h, 0.0, 1.0]);
    let want_b = DMatrix::from_row_slice(2, 1, &[h * h / 2.0, h]);
    assert!((&p.model.a - want_a).abs().max() <= 1e-15);
    assert!((&p.model.b - want_b).abs().max() <= 1e-15);
}

#[test]
fn discrete_models_are_taken_as_written_and_augmented_for_input_rate() {
    let text = "name = \"d\"\nhorizon = 3\n[model]\nkind = \"discrete\"\n\
                a = [[0.9, 0.1], [0, 0.8]]\nb = [[0], [0.5]]\ninput_rate = true\n\
                [cost]\nq = [1, 1, 0]\nr = [1]\n";
    let p = parse(text, "d.toml").unwrap_or_else(|e| panic!("{e}"));
    // paper eq. 6: (x, u) with x+ = A x + B (u + du), u+ = u + du.
    let want_a = DMatrix::from_row_slice(3, 3, &[0.9, 0.1, 0.0, 0.0, 0.8, 0.5, 0.0, 0.0, 1.0]);
    let want_b = DMatrix::from_row_slice(3, 1, &[0.0, 0.5, 1.0]);
    assert_eq!(p.model.a, want_a);
    assert_eq!(p.model.b, want_b);
    assert_eq!(p.state_names, ["x1", "x2", "u1"]);
    assert_eq!(p.input_names, ["du1"]);
}
