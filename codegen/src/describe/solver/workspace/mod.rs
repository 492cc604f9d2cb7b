//! The workspace of the solve: every array, scalar and parameter the
//! description reads or writes, allocated once per trace in a fixed order
//! (the order names them in the emitted code and fixes the workspace's
//! layout). [`allocate`] lays out the array groups ([`arrays`]), then the
//! scalars ([`mod@scalars`]) and the parameters ([`mod@params`]).

use super::Row;
use crate::describe::ir::*;
use crate::describe::trace::Tracer;
use crate::spec::problem::Problem;

mod arrays;
mod params;
mod scalars;

use arrays::*;
use params::params;
use scalars::scalars;

pub(super) struct Arrays {
    pub(super) x: ArrayId,
    pub(super) du: ArrayId,
    pub(super) nu: ArrayId,
    pub(super) nuf: Option<ArrayId>,
    pub(super) s: Option<ArrayId>,
    pub(super) dx: ArrayId,
    pub(super) ddu: ArrayId,
    pub(super) dnu: ArrayId,
    pub(super) dnuf: Option<ArrayId>,
    pub(super) ds: Option<ArrayId>,
    pub(super) t_row: Option<ArrayId>,
    pub(super) dt_row: Option<ArrayId>,
    pub(super) h_row: Option<ArrayId>,
    pub(super) hss: Option<ArrayId>,
    pub(super) inv_t: Option<ArrayId>,
    pub(super) inv_s: Option<ArrayId>,
    pub(super) rs: Option<ArrayId>,
    pub(super) rlin: ArrayId,
    pub(super) rd: ArrayId,
    pub(super) t_try: Option<ArrayId>,
    pub(super) rlin_try: ArrayId,
    pub(super) dlin: ArrayId,
    pub(super) rtd: ArrayId,
    pub(super) phi_l: ArrayId,
    pub(super) phi_invd: ArrayId,
    pub(super) rp: ArrayId,
    pub(super) rpf: Option<ArrayId>,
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
    pub(super) lin: ArrayId,
    // The Riccati recursion (factor/riccati.rs); pruned when the Schur
    // complement is used, as the Schur arrays are when Riccati is.
    pub(super) ric_p: ArrayId,
    pub(super) ric_pv: ArrayId,
    pub(super) ric_k: ArrayId,
    pub(super) ric_kk: ArrayId,
    pub(super) ric_pi: Option<ArrayId>,
    pub(super) ric_z: Option<ArrayId>,
    pub(super) ric_gamma: Option<ArrayId>,
    pub(super) ric_ed0: Option<ArrayId>,
}

pub(super) struct Scalars {
    /// Only where the spec warm-starts (`solver.warm_start`): nothing
    /// else reads it, and an unread field is a warning in the user's build.
    pub(super) warm: Option<ScalarId>,
    pub(super) left: ScalarId,
    pub(super) res2: ScalarId,
    pub(super) rp2: ScalarId,
    pub(super) gamma: ScalarId,
    pub(super) step: ScalarId,
    pub(super) ok: ScalarId,
    pub(super) n2: ScalarId,
    pub(super) fin: ScalarId,
    pub(super) primal: ScalarId,
    pub(super) dual: ScalarId,
    pub(super) start: ScalarId,
    pub(super) capped: ScalarId,
    pub(super) finite: ScalarId,
    pub(super) iterations: ScalarId,
    pub(super) factored: ScalarId,
    pub(super) status_factored: ScalarId,
    pub(super) moved: ScalarId,
    pub(super) params_ok: ScalarId,
    pub(super) start2: ScalarId,
    pub(super) code: ScalarId,
    pub(super) rd2: ScalarId,
    pub(super) broken: ScalarId,
    pub(super) floor2: ScalarId,
}

pub(super) struct Params {
    pub(super) x0: ParamId,
    pub(super) w: ParamId,
    pub(super) target: ParamId,
    pub(super) bounds: Vec<ParamId>,
    pub(super) poly_a: Vec<ParamId>,
    pub(super) poly_b: Vec<ParamId>,
    /// The run-time `A` and `B` (`[model] runtime`).
    pub(super) model: super::ModelParams,
    /// The run-time diagonal weights (`[cost] runtime`).
    pub(super) weights: super::WeightParams,
}

/// The sizes every array group is laid out by.
#[derive(Clone, Copy)]
struct Sizes {
    nx: usize,
    nu: usize,
    /// Terminal equality rows.
    nf: usize,
    /// The horizon T.
    th: usize,
    /// A stage's variables, nx + nu.
    n: usize,
    /// T + 1.
    stages: usize,
    /// The most rows of any stage.
    max_rows: usize,
    /// The most soft rows of any stage.
    max_soft: usize,
}

/// Allocate the workspace of `problem` (with stage rows `rows`): the array
/// groups in their fixed order, then the scalars, then the parameters.
pub(super) fn allocate(
    t: &mut Tracer,
    problem: &Problem,
    rows: &[Vec<Row>],
    full_p: bool,
) -> (Arrays, Scalars, Params) {
    let (nx, nu, nf, th) = (
        problem.nx(),
        problem.nu(),
        problem.terminal.len(),
        problem.horizon,
    );
    let max_rows = rows.iter().map(|r| r.len()).max().unwrap_or(0);
    let max_soft = rows
        .iter()
        .map(|r| r.iter().filter(|x| x.soft.is_some()).count())
        .max()
        .unwrap_or(0);
    let z = Sizes {
        nx,
        nu,
        nf,
        th,
        n: nx + nu,
        stages: th + 1,
        max_rows,
        max_soft,
    };

    let Point { x, du, nu, nuf, s } = point(t, z);
    let Direction {
        dx,
        ddu,
        dnu,
        dnuf,
        ds,
    } = direction(t, z);
    let RowTerms {
        t_row,
        dt_row,
        h_row,
        hss,
        inv_t,
        inv_s,
        rs,
    } = row_terms(t, z);
    let Residuals {
        rd,
        t_try,
        rlin_try,
        rlin,
        dlin,
    } = residuals(t, z);
    let StageBlocks {
        rtd,
        phi_l,
        phi_invd,
        rp,
        rpf,
    } = stage_blocks(t, z);
    let Schur {
        yee,
        ydd,
        yde,
        ev,
        dv,
        ydf,
        yff,
        fv,
        yl,
        yinvd,
        g,
        yhat,
        gf,
        ylf,
        yinvdf,
        yhatf,
    } = schur(t, z);
    let lin = linear_cost(t, problem, z);
    let Riccati {
        ric_p,
        ric_pv,
        ric_k,
        ric_kk,
        ric_pi,
        ric_z,
        ric_gamma,
        ric_ed0,
    } = riccati(t, z, full_p);
    let a = Arrays {
        x,
        du,
        nu,
        nuf,
        s,
        dx,
        ddu,
        dnu,
        dnuf,
        ds,
        t_row,
        dt_row,
        h_row,
        hss,
        inv_t,
        inv_s,
        rs,
        rd,
        t_try,
        rlin_try,
        rlin,
        dlin,
        rtd,
        phi_l,
        phi_invd,
        rp,
        rpf,
        yee,
        ydd,
        yde,
        ev,
        dv,
        ydf,
        yff,
        fv,
        yl,
        yinvd,
        g,
        yhat,
        gf,
        ylf,
        yinvdf,
        yhatf,
        lin,
        ric_p,
        ric_pv,
        ric_k,
        ric_kk,
        ric_pi,
        ric_z,
        ric_gamma,
        ric_ed0,
    };
    (
        a,
        scalars(t, problem.settings.warm_start),
        params(t, problem),
    )
}
