//! What the control loop needs from an MPC solver, whoever implements it
//! (the generated modules through [`crate::adapter::LoopSolver`], or an
//! adapter around the reference solver).
//!
//! Sizes are const generics so the loop stays allocation-free: `NX` states,
//! `NU` decisions (input changes), `NY` outputs (positions), horizon `H`.

/// States of one axis: `(p, v, a, u)`, `u` the last applied input (paper eq. 6).
pub const AXIS_NX: usize = 4;
/// States of the planar model: both axes stacked, `(p_x v_x a_x u_x p_y v_y a_y u_y)`.
pub const PLANAR_NX: usize = 8;

/// The discrete model `x+ = A x + B du + w`, `r = C x` (row-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model<const NX: usize, const NU: usize, const NY: usize> {
    pub a: [[f64; NX]; NX],
    pub b: [[f64; NU]; NX],
    pub c: [[f64; NX]; NY],
}

/// The run-time vectors of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setup<const NX: usize> {
    /// Current state estimate x(0).
    pub x0: [f64; NX],
    /// Disturbance estimate, added to every predicted step.
    pub w: [f64; NX],
    /// Target state xS (eq. 10).
    pub target: [f64; NX],
}

/// How a solve ended: the generated solvers' `StatusCode`, variant for
/// variant (the control crate depends on no generator; the adapters map
/// the codes by name, so a new code fails to compile until it is added).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StatusCode {
    /// Measured at the returned point: the dynamics and every hard row hold
    /// within the primal tolerance; finite, moved, residual not grown.
    Ok,
    /// The plan does not satisfy the dynamics yet (a fixed-iteration solve
    /// not converged); its first input is still the solve's best move.
    PrimalResidual,
    /// The residual norm grew over the solve.
    ResidualGrew,
    /// No iteration moved: the solver returned its start (and starts cold next).
    Stalled,
    /// The solution is not finite (the solver starts cold next).
    NotFinite,
    /// A parameter is not finite or run-time bounds cross: nothing was
    /// computed and the solver kept its warm start.
    InvalidParams,
    /// A hard row is broken at the returned point: no start inside every
    /// hard row was found (the solver starts cold next).
    HardRowBroken,
}

impl StatusCode {
    /// Every code, in the order of [`StatusCounts`].
    pub const ALL: [StatusCode; 7] = [
        StatusCode::Ok,
        StatusCode::PrimalResidual,
        StatusCode::ResidualGrew,
        StatusCode::Stalled,
        StatusCode::NotFinite,
        StatusCode::InvalidParams,
        StatusCode::HardRowBroken,
    ];

    /// The generated solvers' spelling in lower case (`solve`'s JSON).
    pub fn name(self) -> &'static str {
        match self {
            StatusCode::Ok => "ok",
            StatusCode::PrimalResidual => "primal_residual",
            StatusCode::ResidualGrew => "residual_grew",
            StatusCode::Stalled => "stalled",
            StatusCode::NotFinite => "not_finite",
            StatusCode::InvalidParams => "invalid_params",
            StatusCode::HardRowBroken => "hard_row_broken",
        }
    }

    /// The plan may be used: `Ok` or `PrimalResidual`.
    pub fn is_usable(self) -> bool {
        matches!(self, StatusCode::Ok | StatusCode::PrimalResidual)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Solves counted per [`StatusCode`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StatusCounts(pub [u32; 7]);

impl StatusCounts {
    /// One more solve that ended with `code`.
    pub fn add(&mut self, code: StatusCode) {
        self.0[code.index()] = self.0[code.index()].saturating_add(1);
    }

    /// Both counts summed.
    pub fn merge(&mut self, other: &StatusCounts) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a = a.saturating_add(b);
        }
    }

    /// The solves that ended with `code`.
    pub fn get(&self, code: StatusCode) -> u32 {
        self.0[code.index()]
    }

    /// The solves whose plan could not be used (every code but `Ok` and
    /// `PrimalResidual`).
    pub fn bad(&self) -> u32 {
        StatusCode::ALL
            .iter()
            .filter(|c| !c.is_usable())
            .map(|&c| self.get(c))
            .fold(0, u32::saturating_add)
    }
}

/// The outcome of one solve, as the loop sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveStatus {
    /// How the solve ended.
    pub code: StatusCode,
    /// `code.is_usable()`: the plan may be used.
    pub good: bool,
    pub finite: bool,
    pub iterations: u32,
    pub primal_residual: f64,
    pub dual_residual: f64,
    pub start_residual: f64,
}

/// Run-time position bounds of one axis (the operating rectangle's sides).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionBounds {
    pub lower: f64,
    pub upper: f64,
}

/// Run-time polytope rows on `(p_x, p_y)` per stage `k = 1..=H` (index
/// `k - 1`): `a[k][i] . (p_x, p_y) <= b[k][i]`, `R` rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polytopes<const R: usize, const H: usize> {
    pub a: [[[f64; 2]; R]; H],
    pub b: [[f64; R]; H],
}

impl<const R: usize, const H: usize> Polytopes<R, H> {
    /// Rows `0 <= 1` everywhere (no constraint).
    pub const fn open() -> Self {
        Polytopes {
            a: [[[0.0; 2]; R]; H],
            b: [[1.0; R]; H],
        }
    }
}

/// A fixed-size MPC solver with warm start.
pub trait Mpc<const NX: usize, const NU: usize, const NY: usize, const H: usize> {
    /// The run-time constraint data besides x0, w and xS.
    type Constraints;

    fn model(&self) -> &Model<NX, NU, NY>;

    /// Eq. 10: the target state for a position setpoint and disturbance estimate.
    fn target_state(&self, setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX];

    /// One solve (warm-started from the previous one when the solver does that).
    fn solve(&mut self, setup: &Setup<NX>, constraints: &Self::Constraints) -> SolveStatus;

    /// Planned input changes du(0..H) of the last solve.
    fn inputs(&self) -> &[[f64; NU]; H];

    /// Predicted states x(1..=H) of the last solve.
    fn states(&self) -> &[[f64; NX]; H];

    /// Forget the warm start.
    fn reset(&mut self);
}

/// A per-axis solver: state `(p, v, a, u)`, run-time bounds on `p`.
pub trait AxisMpc<const H: usize>: Mpc<AXIS_NX, 1, 1, H, Constraints = PositionBounds> {}
impl<const H: usize, T: Mpc<AXIS_NX, 1, 1, H, Constraints = PositionBounds>> AxisMpc<H> for T {}

/// The planar solver: both axes, 4 run-time polytope rows per stage on the positions.
pub trait PlanarMpc<const H: usize>:
    Mpc<PLANAR_NX, 2, 2, H, Constraints = Polytopes<{ crate::polygon::FACES }, H>>
{
}
impl<const H: usize, T> PlanarMpc<H> for T where
    T: Mpc<PLANAR_NX, 2, 2, H, Constraints = Polytopes<{ crate::polygon::FACES }, H>>
{
}
