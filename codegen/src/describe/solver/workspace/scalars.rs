//! The workspace's scalars, in their fixed order.

use super::Scalars;
use crate::describe::trace::Tracer;

/// The scalars of the solve: the line search's state, the status it returns
/// and the flags that carry between iterations and solves.
/// `warm` only where the solver warm-starts (`warm_start`).
pub(super) fn scalars(t: &mut Tracer, warm_start: bool) -> Scalars {
    Scalars {
        warm: warm_start.then(|| {
            t.scalar(
                "warm",
                "1 when the workspace holds a solution to warm-start from",
            )
        }),
        left: t.scalar(
            "backtracks_left",
            "shrinks the decrease phase may still make",
        ),
        res2: t.scalar("residual2", "||r||^2 at the current point"),
        rp2: t.scalar("primal2", "||r_p||^2 at the current point"),
        gamma: t.scalar(
            "gamma",
            "max_i -dt_i / t_i: the step is feasible iff step * gamma < 1",
        ),
        step: t.scalar("step", "line search step"),
        ok: t.scalar("accepted", "1 when the line search phase found its step"),
        n2: t.scalar("trial2", "||r||^2 at the trial step"),
        fin: t.scalar(
            "finite_sum",
            "sum of 0 * v over the solution: 0 iff all finite",
        ),
        primal: t.scalar("status_primal", "||r_p|| at the returned point"),
        dual: t.scalar("status_dual", "||(r_d, r_s)|| at the returned point"),
        start: t.scalar("status_start", "||r|| at the starting point"),
        capped: t.scalar("status_capped", "1 when a line search hit its cap"),
        finite: t.scalar("status_finite", "1 when the solution is finite"),
        iterations: t.scalar("status_iterations", "Newton iterations done"),
        factored: t.scalar(
            "factored",
            "1 while every pivot of this iteration's factorisation is positive and finite",
        ),
        status_factored: t.scalar(
            "status_factored",
            "1 when every iteration's factorisation gave a direction",
        ),
        moved: t.scalar("moved", "1 once an iteration of this solve moved the point"),
        params_ok: t.scalar(
            "params_ok",
            "1 when the parameters are finite and the run-time bounds do not cross",
        ),
        start2: t.scalar("start2", "||r||^2 at the starting point"),
        code: t.scalar(
            "status_code",
            "the solve's status code (StatusCode as a number)",
        ),
        rd2: t.scalar(
            "dual2",
            "||(r_d, r_s)||^2 at a point formed from (z, s, nu), summed on its own",
        ),
        broken: t.scalar(
            "hard_broken",
            "max(0, max_i -t_i) over the hard rows at a point formed from (z, s, nu)",
        ),
        floor2: t.scalar(
            "primal_scale2",
            "sum over the primal rows of (|x(k+1)| + |A x(k)| + |B du(k)| + |w|)^2 at the returned point: the scale of r_p's rounding",
        ),
    }
}
