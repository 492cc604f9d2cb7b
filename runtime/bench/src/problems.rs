//! The bench problems and their specs.
//!
//! The shipped specs are compiled in from `generated/models/`; the axis
//! model at T = 10, 30 and 60 is the shipped axis spec with another name and
//! horizon, written by `runtime/bench/build.rs` into `OUT_DIR/bench-models/`.
//! The quadrotor is shipped at both of its horizons (`crazyflie.toml`,
//! `crazyflie_t20.toml`).

use fastmpc_codegen::Problem;

/// One problem of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemId {
    AxisT10,
    AxisT20,
    AxisT30,
    AxisT60,
    Planar,
    Masses,
    CrazyflieT10,
    CrazyflieT20,
}

/// What kind of closed loop drives a problem's instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// One AR.Drone axis: a position setpoint, a run-time band on p.
    Axis,
    /// Both axes: a 2-D setpoint, a polytope (rotated rectangle) on (p_x, p_y).
    Planar,
    /// Wang and Boyd's masses: regulation under random kicks.
    Masses,
    /// The Crazyflie at hover: a 3-D position setpoint, no run-time rows.
    Quadrotor,
}

impl ProblemId {
    /// Every problem, in table order.
    pub const ALL: [ProblemId; 8] = [
        ProblemId::AxisT10,
        ProblemId::AxisT20,
        ProblemId::AxisT30,
        ProblemId::AxisT60,
        ProblemId::Planar,
        ProblemId::Masses,
        ProblemId::CrazyflieT10,
        ProblemId::CrazyflieT20,
    ];

    /// The problems that are shipped specs (`generated/models/*.toml`), as
    /// they are: the closed-loop tables run these.
    pub const SHIPPED: [ProblemId; 5] = [
        ProblemId::AxisT20,
        ProblemId::Planar,
        ProblemId::Masses,
        ProblemId::CrazyflieT10,
        ProblemId::CrazyflieT20,
    ];

    /// The model's name (the JSON's `problem`).
    pub fn model(self) -> &'static str {
        match self {
            ProblemId::Planar => "ardrone_planar",
            ProblemId::Masses => "masses",
            ProblemId::CrazyflieT10 | ProblemId::CrazyflieT20 => "crazyflie",
            _ => "ardrone_axis",
        }
    }

    /// The horizon T.
    pub fn horizon(self) -> usize {
        match self {
            ProblemId::AxisT10 | ProblemId::CrazyflieT10 => 10,
            ProblemId::AxisT20 | ProblemId::Planar | ProblemId::CrazyflieT20 => 20,
            ProblemId::AxisT30 | ProblemId::Masses => 30,
            ProblemId::AxisT60 => 60,
        }
    }

    /// `<model>_t<T>`, the name on the command line.
    pub fn key(self) -> String {
        format!("{}_t{}", self.model(), self.horizon())
    }

    /// The problem named `key` (see [`ProblemId::key`]).
    pub fn from_key(key: &str) -> Result<ProblemId, String> {
        ProblemId::ALL
            .into_iter()
            .find(|p| p.key() == key)
            .ok_or_else(|| {
                let keys: Vec<String> = ProblemId::ALL.iter().map(|p| p.key()).collect();
                format!(
                    "unknown bench problem `{key}`; expected one of {}",
                    keys.join(", ")
                )
            })
    }

    pub fn family(self) -> Family {
        match self {
            ProblemId::Planar => Family::Planar,
            ProblemId::Masses => Family::Masses,
            ProblemId::CrazyflieT10 | ProblemId::CrazyflieT20 => Family::Quadrotor,
            _ => Family::Axis,
        }
    }

    /// The spec's text and the file it stands for (in errors).
    fn spec(self) -> (&'static str, &'static str) {
        match self {
            ProblemId::AxisT10 => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_axis_t10.toml"
                )),
                "OUT_DIR/bench-models/ardrone_axis_t10.toml",
            ),
            ProblemId::AxisT20 => (
                include_str!("../../../generated/models/ardrone_axis.toml"),
                "generated/models/ardrone_axis.toml",
            ),
            ProblemId::AxisT30 => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_axis_t30.toml"
                )),
                "OUT_DIR/bench-models/ardrone_axis_t30.toml",
            ),
            ProblemId::AxisT60 => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_axis_t60.toml"
                )),
                "OUT_DIR/bench-models/ardrone_axis_t60.toml",
            ),
            ProblemId::Planar => (
                include_str!("../../../generated/models/ardrone_planar.toml"),
                "generated/models/ardrone_planar.toml",
            ),
            ProblemId::Masses => (
                include_str!("../../../generated/models/masses.toml"),
                "generated/models/masses.toml",
            ),
            ProblemId::CrazyflieT10 => (
                include_str!("../../../generated/models/crazyflie.toml"),
                "generated/models/crazyflie.toml",
            ),
            ProblemId::CrazyflieT20 => (
                include_str!("../../../generated/models/crazyflie_t20.toml"),
                "generated/models/crazyflie_t20.toml",
            ),
        }
    }

    /// The validated problem (the one its generated modules were built from).
    pub fn load(self) -> Result<Problem, String> {
        let (text, file) = self.spec();
        let problem = fastmpc_codegen::parse(text, file).map_err(|e| e.to_string())?;
        if problem.horizon != self.horizon() {
            return Err(format!(
                "{file}: field `horizon`: expected {} for the bench problem {}, found {}",
                self.horizon(),
                self.key(),
                problem.horizon
            ));
        }
        Ok(problem)
    }
}
