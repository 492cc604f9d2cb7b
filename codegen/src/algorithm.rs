//! The rules the method fixes, in one place: the constants of the start and
//! of the line search, the pivot rule, the status rules and the enums the
//! emitted code exposes. The reference solver ([`crate::reference`]) and
//! the solver description ([`crate::describe`]) both read them from here,
//! so the two cannot disagree on a margin or on when a solve is `Ok`.
//!
//! docs/method.md gives the reasons for each value.

// The start (docs/method.md, "The start").

/// Slack of a soft row above its violation at the start of a solve.
pub const SLACK_MARGIN: f64 = 1e-3;

/// Fraction of the way to the nearest boundary phase 1 of the line search
/// steps when `max_backtracks` shrinks have not made the step feasible.
pub const FRACTION_TO_BOUNDARY: f64 = 0.99;

/// Fraction of a hard box's width the start is pulled inside by.
pub const PULL_INSIDE: f64 = 0.01;

// Phase 1: projections onto the hard rows that are not boxes.

/// Sweeps of projections onto the hard rows that are not boxes.
pub const PHASE1_SWEEPS: usize = 4;

/// Floor of `||a||^2` in a projection: a row whose coefficients are all
/// zero at run time moves nothing (`c * 0`) instead of dividing by zero.
pub const PHASE1_MIN_NORM2: f64 = 1e-30;

// The pivot rule of the constant blocks folded at generation.

/// How far below its diagonal entry a pivot of Phi's constant block may
/// fall before it counts as zero: far above the 1e-16 relative rounding
/// that leaves an exactly singular block, far below a weight drawn by hand.
pub const PIVOT_CANCELLATION: f64 = 1e-10;

// What a solve reports.

/// How many unit roundoffs of a primal row's scale its rounding may reach
/// ([`Precision::primal_floor`]): the stored point rounds each term once, the
/// row's sum rounds once per term, and the Newton step that produced the
/// point was itself solved in rounded arithmetic, so the floor grows with
/// the Newton system's conditioning. Measured on the f32 closed loops of the
/// shipped models (tests/tests/suite/f32_accuracy.rs, 500 solves each), the f32
/// status differs from the f64 one on at most 94 solves at 64 (the run-time
/// model `crazyflie_ltv`), 2 at 128, 1 at 256 and none at 1024; 256 keeps the
/// floor within 1.5e-5 per unit of scale in f32 and 3e-14 in f64.
pub const PRIMAL_FLOOR_FACTOR: f64 = 256.0;

/// How a solve ended (the generated solvers report the same codes). One
/// code per solve, the most serious that applies, in this order: a solve
/// with invalid parameters does nothing; then a solution that is not
/// finite, a hard row broken at the returned point, a solve in which no
/// iteration moved, a residual that grew, a primal residual above
/// `Settings::primal_tolerance`. Every test is made on residuals measured at
/// the returned point. After `NotFinite`, `HardRowBroken` or `Stalled` the
/// next solve starts cold by itself. The first input of an `Ok` or
/// `PrimalResidual` solve is usable ([`StatusCode::is_usable`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum StatusCode {
    /// Finite, moved, residual not grown; at the returned point (measured)
    /// the primal residual and every hard row's violation are within
    /// `Settings::primal_tolerance`.
    Ok = 0,
    /// `||r_p||` at the returned point is above the tolerance, and above what
    /// rounding in the solver's precision explains
    /// ([`Precision::primal_floor`]): the plan does
    /// not yet satisfy the dynamics or the terminal rows (a fixed number of
    /// Newton iterations that took short steps, or a terminal equality the
    /// input bounds cannot reach). Its first input is the solve's best move.
    PrimalResidual = 1,
    /// The residual norm at the returned point is above the start's.
    ResidualGrew = 2,
    /// No iteration moved the point (every step 0): the solve returned its start.
    Stalled = 3,
    /// A hard row is broken at the returned point by more than the primal
    /// tolerance (`t_i < -primal_tolerance`, measured from the point): the
    /// start's phase 1 found no point inside every hard row (their common
    /// interior is empty or too thin), so the iterates were outside the
    /// barrier's domain. The next solve starts cold.
    HardRowBroken = 6,
    /// The solution or its residual is not finite.
    NotFinite = 4,
    /// A parameter is not finite, or run-time bounds cross (a hard box with
    /// no interior, a soft box with lower > upper): nothing was computed and
    /// the warm start is kept.
    InvalidParams = 5,
}

impl StatusCode {
    /// Every code, by value.
    pub const ALL: [StatusCode; 7] = [
        StatusCode::Ok,
        StatusCode::PrimalResidual,
        StatusCode::ResidualGrew,
        StatusCode::Stalled,
        StatusCode::NotFinite,
        StatusCode::InvalidParams,
        StatusCode::HardRowBroken,
    ];

    /// The name in the C API (`<PREFIX>_STATUS_<NAME>`).
    pub fn c_name(self) -> &'static str {
        match self {
            StatusCode::Ok => "OK",
            StatusCode::ResidualGrew => "RESIDUAL_GREW",
            StatusCode::PrimalResidual => "PRIMAL_RESIDUAL",
            StatusCode::Stalled => "STALLED",
            StatusCode::NotFinite => "NOT_FINITE",
            StatusCode::InvalidParams => "INVALID_PARAMS",
            StatusCode::HardRowBroken => "HARD_ROW_BROKEN",
        }
    }

    /// The Rust variant name.
    pub fn rust_name(self) -> &'static str {
        match self {
            StatusCode::Ok => "Ok",
            StatusCode::ResidualGrew => "ResidualGrew",
            StatusCode::PrimalResidual => "PrimalResidual",
            StatusCode::Stalled => "Stalled",
            StatusCode::NotFinite => "NotFinite",
            StatusCode::InvalidParams => "InvalidParams",
            StatusCode::HardRowBroken => "HardRowBroken",
        }
    }

    /// What the code means, for the emitted docs.
    pub fn doc(self) -> &'static str {
        match self {
            StatusCode::Ok => {
                "Finite, moved, residual not grown; measured at the returned point: primal residual within PRIMAL_TOLERANCE (or within the rounding of its rows in this precision) and every hard row's violation within PRIMAL_TOLERANCE."
            }
            StatusCode::ResidualGrew => {
                "The residual norm at the returned point is above the start's."
            }
            StatusCode::PrimalResidual => {
                "||r_p|| (dynamics and terminal rows) at the returned point is above PRIMAL_TOLERANCE (solver.primal_tolerance) and above the rounding of its rows in this precision."
            }
            StatusCode::Stalled => {
                "No iteration moved the point: the solve returned its start (the next solve starts cold)."
            }
            StatusCode::NotFinite => {
                "The solution or its residual is not finite (the next solve starts cold)."
            }
            StatusCode::InvalidParams => {
                "A parameter is not finite or run-time bounds cross: nothing computed, the warm start kept."
            }
            StatusCode::HardRowBroken => {
                "A hard row is broken at the returned point by more than PRIMAL_TOLERANCE: no start inside every hard row was found (the next solve starts cold)."
            }
        }
    }

    /// The code of a value (as the workspace stores it).
    pub fn from_value(v: f64) -> StatusCode {
        Self::ALL
            .into_iter()
            .find(|c| *c as u8 as f64 == v)
            .unwrap_or(StatusCode::NotFinite)
    }

    /// Whether the solve's first input may be applied: `Ok`, or
    /// `PrimalResidual` (not converged yet, still the solve's best move).
    pub fn is_usable(self) -> bool {
        matches!(self, StatusCode::Ok | StatusCode::PrimalResidual)
    }

    /// Whether the next solve starts cold after this one.
    pub fn forgets_warm_start(self) -> bool {
        matches!(
            self,
            StatusCode::Stalled | StatusCode::NotFinite | StatusCode::HardRowBroken
        )
    }
}

/// How the Newton system `[Phi C'; C 0]` is factored (docs/method.md sections 2
/// and 8). Both give the same exact Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Factorization {
    /// The cheaper of the two that applies (decided when the spec is validated).
    #[default]
    Auto,
    /// The Schur complement `Y = C Phi^-1 C'` (Wang and Boyd): needs every
    /// Phi block positive definite (every variable weighted or bounded).
    Schur,
    /// A Riccati recursion over the stages: needs only `R + B' P B > 0`, so
    /// it takes semi-definite state weights.
    Riccati,
}

impl Factorization {
    /// The spec's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Factorization::Auto => "auto",
            Factorization::Schur => "schur",
            Factorization::Riccati => "riccati",
        }
    }

    /// How the emitted code solves the Newton system, for its module doc.
    pub fn summary(self) -> &'static str {
        match self {
            Factorization::Auto => "by the cheaper of the Schur complement and a Riccati recursion",
            Factorization::Schur => {
                "through the Schur complement Y = C Phi^-1 C' (Wang and Boyd), Phi_k and Y factored as L D L'"
            }
            Factorization::Riccati => {
                "by a Riccati recursion over the stages, R + B' P B factored as L D L'"
            }
        }
    }
}

/// The floating-point type of a generated solver (`solver.precision`). The
/// description is the same; every constant the spec fixes is computed in f64
/// and rounded once to the solver's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// `f64` in Rust, `double` in C.
    #[default]
    F64,
    /// `f32` in Rust, `float` in C (single-precision FPUs: Cortex-M4F, M7).
    F32,
}

impl Precision {
    /// The unit roundoff: half the distance from 1 to the next number.
    pub fn unit_roundoff(self) -> f64 {
        match self {
            Precision::F64 => f64::EPSILON / 2.0,
            Precision::F32 => f32::EPSILON as f64 / 2.0,
        }
    }

    /// The primal residual a returned point may carry from rounding alone,
    /// per unit of its rows' scale: `PRIMAL_FLOOR_FACTOR` times the unit
    /// roundoff. The status counts a point as primal-feasible when
    /// `||r_p||^2 <= primal_tolerance^2 + floor^2 * sum_i s_i^2`, where `s_i`
    /// sums the magnitudes of row i's terms (`|x(k+1)| + |A x(k)| + |B du(k)|
    /// + |w|`, for a terminal row `|x_j(T)| + |value|`): below that a
    /// residual cannot be told from the rounding of the stored point and of
    /// forming the row. In f64 it is about 1e-14 per unit, far below any
    /// tolerance a spec sets; in f32 it is what lets an f32 solve that is as
    /// good as f32 can store report `Ok`.
    pub fn primal_floor(self) -> f64 {
        PRIMAL_FLOOR_FACTOR * self.unit_roundoff()
    }

    /// The spec's spelling (also the Rust type's name).
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }

    /// Parse the spec's spelling (the CLI's `--precision`).
    pub fn from_name(name: &str) -> Option<Precision> {
        match name {
            "f64" => Some(Precision::F64),
            "f32" => Some(Precision::F32),
            _ => None,
        }
    }

    /// Bytes of one value.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }

    /// `x` rounded once to this precision (as the generated solver holds it).
    pub fn round(self, x: f64) -> f64 {
        match self {
            Precision::F64 => x,
            Precision::F32 => f64::from(x as f32),
        }
    }
}
