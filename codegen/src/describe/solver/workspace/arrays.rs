//! The workspace's arrays, group by group in their fixed order: each group
//! is what one part of the algorithm keeps per stage, sized by [`Sizes`].

use super::Sizes;
use crate::describe::ir::*;
use crate::describe::trace::Tracer;
use crate::spec::problem::Problem;

/// An array allocated only when `cond` (a stage has soft rows, the problem
/// terminal rows, ...): absent, it takes no place in the workspace.
fn opt(t: &mut Tracer, cond: bool, name: &str, doc: &str, st: usize, w: usize) -> Option<ArrayId> {
    cond.then(|| t.array(name, doc, st, w))
}

/// [`opt`] for a scratch array ([`Tracer::scratch_array`]).
fn opt_scratch(
    t: &mut Tracer,
    cond: bool,
    name: &str,
    doc: &str,
    st: usize,
    w: usize,
) -> Option<ArrayId> {
    cond.then(|| t.scratch_array(name, doc, st, w))
}

/// The point the solve iterates: the states and decisions, the multipliers
/// of the equality rows and the soft rows' slacks. What a warm start keeps.
pub(super) struct Point {
    pub(super) x: ArrayId,
    pub(super) du: ArrayId,
    pub(super) nu: ArrayId,
    pub(super) nuf: Option<ArrayId>,
    pub(super) s: Option<ArrayId>,
}

pub(super) fn point(t: &mut Tracer, z: Sizes) -> Point {
    let Sizes {
        nx,
        nu,
        nf,
        th,
        stages,
        max_soft,
        ..
    } = z;
    Point {
        x: t.array(
            "x",
            "predicted states x(k), k = 0..=T (x(0) = x0)",
            stages,
            nx,
        ),
        du: t.array("du", "decisions du(k), k = 0..T", stages, nu),
        nu: t.array(
            "nu",
            "multipliers of the dynamics rows, one block per step",
            th,
            nx,
        ),
        nuf: opt(
            t,
            nf > 0,
            "nu_terminal",
            "multipliers of the terminal equalities",
            1,
            nf,
        ),
        s: opt(
            t,
            max_soft > 0,
            "slack",
            "slacks of the soft rows, per stage",
            stages,
            max_soft,
        ),
    }
}

/// The Newton direction of every part of the point, rebuilt each iteration.
pub(super) struct Direction {
    pub(super) dx: ArrayId,
    pub(super) ddu: ArrayId,
    pub(super) dnu: ArrayId,
    pub(super) dnuf: Option<ArrayId>,
    pub(super) ds: Option<ArrayId>,
}

pub(super) fn direction(t: &mut Tracer, z: Sizes) -> Direction {
    let Sizes {
        nx,
        nu,
        nf,
        th,
        stages,
        max_soft,
        ..
    } = z;
    Direction {
        dx: t.scratch_array("dx", "Newton direction of x", stages, nx),
        ddu: t.scratch_array("ddu", "Newton direction of du", stages, nu),
        dnu: t.scratch_array("dnu", "Newton direction of nu", th, nx),
        dnuf: opt_scratch(
            t,
            nf > 0,
            "dnu_terminal",
            "Newton direction of the terminal multipliers",
            1,
            nf,
        ),
        ds: opt_scratch(
            t,
            max_soft > 0,
            "dslack",
            "Newton direction of the slacks",
            stages,
            max_soft,
        ),
    }
}

/// Per inequality row: its slack `t_i` and direction, the barrier's
/// curvatures and reciprocals the Newton system and line search reuse, and
/// the soft slacks' residual.
pub(super) struct RowTerms {
    pub(super) t_row: Option<ArrayId>,
    pub(super) dt_row: Option<ArrayId>,
    pub(super) h_row: Option<ArrayId>,
    pub(super) hss: Option<ArrayId>,
    pub(super) inv_t: Option<ArrayId>,
    pub(super) inv_s: Option<ArrayId>,
    pub(super) rs: Option<ArrayId>,
}

pub(super) fn row_terms(t: &mut Tracer, z: Sizes) -> RowTerms {
    let Sizes {
        stages,
        max_rows,
        max_soft,
        ..
    } = z;
    RowTerms {
        t_row: opt_scratch(
            t,
            max_rows > 0,
            "row_slack",
            "t_i = f_i (+ s_i) - a_i' z of every row",
            stages,
            max_rows,
        ),
        dt_row: opt_scratch(
            t,
            max_rows > 0,
            "drow_slack",
            "direction of t_i along the Newton step",
            stages,
            max_rows,
        ),
        h_row: opt_scratch(
            t,
            max_soft > 0,
            "row_curvature",
            "h_i = kappa / t_i^2 of the soft rows",
            stages,
            max_soft,
        ),
        hss: opt_scratch(
            t,
            max_soft > 0,
            "slack_inv_curvature",
            "1 / H_ss,i, H_ss,i = 2 rho2 + h_i + kappa / s_i^2",
            stages,
            max_soft,
        ),
        inv_t: opt_scratch(
            t,
            max_rows > 0,
            "row_inv_slack",
            "1 / t_i",
            stages,
            max_rows,
        ),
        inv_s: opt_scratch(t, max_soft > 0, "inv_slack", "1 / s_i", stages, max_soft),
        rs: opt_scratch(
            t,
            max_soft > 0,
            "slack_residual",
            "r_s,i = rho1 + 2 rho2 s_i - kappa / t_i - kappa / s_i",
            stages,
            max_soft,
        ),
    }
}

/// The dual residual at the current point and at the line search's trial
/// point. Its linear part is kept with that part's change along the step,
/// so a trial point's is `rlin + step dlin`, not recomputed (residual.rs).
pub(super) struct Residuals {
    pub(super) rd: ArrayId,
    pub(super) t_try: Option<ArrayId>,
    pub(super) rlin_try: ArrayId,
    pub(super) rlin: ArrayId,
    pub(super) dlin: ArrayId,
}

pub(super) fn residuals(t: &mut Tracer, z: Sizes) -> Residuals {
    let Sizes {
        n,
        stages,
        max_rows,
        ..
    } = z;
    Residuals {
        rd: t.scratch_array(
            "dual_residual",
            "r_d = 2Hz + g + kappa sum a_i / t_i + C'nu at the current point",
            stages,
            n,
        ),
        t_try: opt_scratch(
            t,
            max_rows > 0,
            "row_slack_trial",
            "t_i at the line search's trial point",
            stages,
            max_rows,
        ),
        rlin_try: t.scratch_array(
            "dual_linear_trial",
            "2Hz + g + C'nu at the trial point",
            stages,
            n,
        ),
        rlin: t.scratch_array(
            "dual_linear",
            "2Hz + g + C'nu (the dual residual without the barrier)",
            stages,
            n,
        ),
        dlin: t.scratch_array(
            "ddual_linear",
            "2H dz + C'dnu (its change along the step)",
            stages,
            n,
        ),
    }
}

/// The Newton system's stage pieces: the reduced dual residual, the factor
/// of each stage's block `Phi_k = L D L'`, and the primal residual.
pub(super) struct StageBlocks {
    pub(super) rtd: ArrayId,
    pub(super) phi_l: ArrayId,
    pub(super) phi_invd: ArrayId,
    pub(super) rp: ArrayId,
    pub(super) rpf: Option<ArrayId>,
}

pub(super) fn stage_blocks(t: &mut Tracer, z: Sizes) -> StageBlocks {
    let Sizes {
        nx,
        nf,
        th,
        n,
        stages,
        ..
    } = z;
    StageBlocks {
        rtd: t.scratch_array(
            "dual_reduced",
            "reduced dual residual rt_d (soft slacks eliminated)",
            stages,
            n,
        ),
        phi_l: t.scratch_array(
            "phi_l",
            "unit lower factor of Phi_k = L D L', packed strict lower",
            stages,
            n * n.saturating_sub(1) / 2,
        ),
        phi_invd: t.scratch_array("phi_inv_d", "1 / D of Phi_k = L D L'", stages, n),
        rp: t.scratch_array(
            "primal_residual",
            "r_p of the dynamics rows, one block per step",
            th,
            nx,
        ),
        rpf: opt_scratch(
            t,
            nf > 0,
            "primal_residual_terminal",
            "r_p of the terminal rows",
            1,
            nf,
        ),
    }
}

/// The Schur complement `Y` of the dynamics rows (factor/schur.rs): its
/// blocks, their factor and the forward-substituted right-hand side.
pub(super) struct Schur {
    pub(super) yee: ArrayId,
    pub(super) ydd: ArrayId,
    pub(super) yde: ArrayId,
    pub(super) ev: ArrayId,
    pub(super) dv: ArrayId,
    pub(super) ydf: Option<ArrayId>,
    pub(super) yff: Option<ArrayId>,
    pub(super) fv: Option<ArrayId>,
    pub(super) yl: ArrayId,
    pub(super) yinvd: ArrayId,
    pub(super) g: ArrayId,
    pub(super) yhat: ArrayId,
    pub(super) gf: Option<ArrayId>,
    pub(super) ylf: Option<ArrayId>,
    pub(super) yinvdf: Option<ArrayId>,
    pub(super) yhatf: Option<ArrayId>,
}

pub(super) fn schur(t: &mut Tracer, z: Sizes) -> Schur {
    let Sizes {
        nx, nf, th, stages, ..
    } = z;
    Schur {
        yee: t.scratch_array(
            "y_ee",
            "E_k Phi_k^-1 E_k' (packed lower)",
            stages,
            nx * (nx + 1) / 2,
        ),
        ydd: t.scratch_array(
            "y_dd",
            "D_k Phi_k^-1 D_k' (packed lower)",
            stages,
            nx * (nx + 1) / 2,
        ),
        yde: t.scratch_array("y_de", "D_k Phi_k^-1 E_k' = Y(k-1, k)", stages, nx * nx),
        ev: t.scratch_array("e_v", "E_k Phi_k^-1 rt_d", stages, nx),
        dv: t.scratch_array("d_v", "D_k Phi_k^-1 rt_d", stages, nx),
        ydf: opt_scratch(
            t,
            nf > 0,
            "y_df",
            "D_T Phi_T^-1 EF' = Y(T-1, F)",
            1,
            nx * nf,
        ),
        yff: opt_scratch(
            t,
            nf > 0,
            "y_ff",
            "EF Phi_T^-1 EF' = Y(F, F) (packed lower)",
            1,
            nf * (nf + 1) / 2,
        ),
        fv: opt_scratch(t, nf > 0, "f_v", "EF Phi_T^-1 rt_d", 1, nf),
        yl: t.scratch_array(
            "y_l",
            "unit lower factor of each diagonal block of Y, packed strict lower",
            th,
            nx * nx.saturating_sub(1) / 2,
        ),
        yinvd: t.scratch_array("y_inv_d", "1 / D of each diagonal block of Y", th, nx),
        g: t.scratch_array(
            "y_g",
            "G_j' = L_(j-1)^-1 Y(j-1, j): the off-diagonal blocks of the factor",
            th,
            nx * nx,
        ),
        yhat: t.scratch_array("y_hat", "D^-1 L^-1 beta, block by block", th, nx),
        gf: opt_scratch(
            t,
            nf > 0,
            "y_g_terminal",
            "G_F' = L_(T-1)^-1 Y(T-1, F)",
            1,
            nx * nf,
        ),
        ylf: opt_scratch(
            t,
            nf > 0,
            "y_l_terminal",
            "unit lower factor of the terminal block",
            1,
            nf * nf.saturating_sub(1) / 2,
        ),
        yinvdf: opt_scratch(
            t,
            nf > 0,
            "y_inv_d_terminal",
            "1 / D of the terminal block",
            1,
            nf,
        ),
        yhatf: opt_scratch(
            t,
            nf > 0,
            "y_hat_terminal",
            "D^-1 L^-1 beta of the terminal block",
            1,
            nf,
        ),
    }
}

/// The Riccati recursion (factor/riccati.rs); pruned when the Schur
/// complement is used, as the Schur arrays are when Riccati is.
pub(super) struct Riccati {
    pub(super) ric_p: ArrayId,
    pub(super) ric_pv: ArrayId,
    pub(super) ric_k: ArrayId,
    pub(super) ric_kk: ArrayId,
    pub(super) ric_pi: Option<ArrayId>,
    pub(super) ric_z: Option<ArrayId>,
    pub(super) ric_gamma: Option<ArrayId>,
    pub(super) ric_ed0: Option<ArrayId>,
}

pub(super) fn riccati(t: &mut Tracer, z: Sizes, full_p: bool) -> Riccati {
    let Sizes {
        nx, nu, nf, stages, ..
    } = z;
    Riccati {
        ric_p: if full_p {
            t.scratch_array(
                "ric_p",
                "P_k of the Riccati recursion, k = 1..=T (nx x nx, both triangles, for the kernels)",
                stages,
                nx * nx,
            )
        } else {
            t.scratch_array(
                "ric_p",
                "P_k of the Riccati recursion, k = 1..=T (packed lower)",
                stages,
                nx * (nx + 1) / 2,
            )
        },
        ric_pv: t.scratch_array(
            "ric_pv",
            "p_k of the Riccati recursion, k = 1..=T",
            stages,
            nx,
        ),
        ric_k: t.scratch_array(
            "ric_k",
            "feedback gains K_k = -Re_k^-1 (St_k + B' P_(k+1) A), k = 1..T (nu x nx, row-major)",
            stages,
            nu * nx,
        ),
        ric_kk: t.scratch_array(
            "ric_kk",
            "feed-forward kk_k = -Re_k^-1 (rt_k + B' (P_(k+1) c_k + p_(k+1)))",
            stages,
            nu,
        ),
        ric_pi: opt_scratch(
            t,
            nf > 0,
            "ric_pi",
            "Pi_k = (A + B K_k)' Pi_(k+1), Pi_T = EF' (nx x n_terminal, row-major)",
            stages,
            nx * nf,
        ),
        ric_z: opt_scratch(
            t,
            nf > 0,
            "ric_z",
            "Z_k = -Re_k^-1 B' Pi_(k+1): du's sensitivity to the terminal multipliers (nu x n_terminal)",
            stages,
            nu * nf,
        ),
        ric_gamma: opt_scratch(
            t,
            nf > 0,
            "ric_gamma",
            "Gamma = sum_k Pi_(k+1)' B Re_k^-1 B' Pi_(k+1) (packed lower)",
            1,
            nf * (nf + 1) / 2,
        ),
        ric_ed0: opt_scratch(
            t,
            nf > 0,
            "ric_ed0",
            "EF dx(T) with the terminal multipliers at 0",
            1,
            nf,
        ),
    }
}

/// `g` of the tracking cost, one per stage when the target is (eq. 11).
pub(super) fn linear_cost(t: &mut Tracer, problem: &Problem, z: Sizes) -> ArrayId {
    let Sizes { nx, th, .. } = z;
    if problem.runtime.per_stage_reference {
        t.array(
            "linear_cost",
            "g of the tracking cost per stage k = 1..=T (index k-1): -2 Q xS(k), -2 Qf xS(T) (eq. 11)",
            th,
            nx,
        )
    } else {
        t.array(
            "linear_cost",
            "g of the tracking cost: -2 Q xS and -2 Qf xS (eq. 11)",
            2,
            nx,
        )
    }
}
