//! The bench problems and their specs.
//!
//! The shipped specs are compiled in from `generated/models/`; the axis
//! model at T = 10, 30 and 60 is the shipped axis spec with another name and
//! horizon, written by `runtime/bench/build.rs` into `OUT_DIR/bench-models/`.
//! The quadrotor is shipped at both of its horizons (`crazyflie.toml`,
//! `crazyflie_t20.toml`). Every shipped spec also exists with each
//! factorisation named (`<name>_schur`, `<name>_riccati`: the shipped spec
//! with `[solver] factorization` set, derived by the same build script).

use fastmpc_codegen::Problem;
use fastmpc_codegen::describe::Program;
use fastmpc_codegen::pipeline;
use fastmpc_codegen::spec::problem::Factorization;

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

    /// Whether this is a shipped spec (one with factorisation variants).
    pub fn is_shipped(self) -> bool {
        ProblemId::SHIPPED.contains(&self)
    }

    /// The `name` of the shipped spec this problem is as it is (the
    /// generated crate's module), `None` for the bench-only horizons.
    pub fn shipped_spec(self) -> Option<&'static str> {
        match self {
            ProblemId::AxisT20 => Some("ardrone_axis"),
            ProblemId::Planar => Some("ardrone_planar"),
            ProblemId::Masses => Some("masses"),
            ProblemId::CrazyflieT10 => Some("crazyflie"),
            ProblemId::CrazyflieT20 => Some("crazyflie_t20"),
            ProblemId::AxisT10 | ProblemId::AxisT30 | ProblemId::AxisT60 => None,
        }
    }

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

    /// The text and file of the shipped spec's variant with factorisation
    /// `f` (`None` for the bench-only horizons and for `auto`).
    fn variant_spec(self, f: Factorization) -> Option<(&'static str, &'static str)> {
        Some(match (self, f) {
            (ProblemId::AxisT20, Factorization::Schur) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_axis_schur.toml"
                )),
                "OUT_DIR/bench-models/ardrone_axis_schur.toml",
            ),
            (ProblemId::AxisT20, Factorization::Riccati) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_axis_riccati.toml"
                )),
                "OUT_DIR/bench-models/ardrone_axis_riccati.toml",
            ),
            (ProblemId::Planar, Factorization::Schur) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_planar_schur.toml"
                )),
                "OUT_DIR/bench-models/ardrone_planar_schur.toml",
            ),
            (ProblemId::Planar, Factorization::Riccati) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/ardrone_planar_riccati.toml"
                )),
                "OUT_DIR/bench-models/ardrone_planar_riccati.toml",
            ),
            (ProblemId::Masses, Factorization::Schur) => (
                include_str!(concat!(env!("OUT_DIR"), "/bench-models/masses_schur.toml")),
                "OUT_DIR/bench-models/masses_schur.toml",
            ),
            (ProblemId::Masses, Factorization::Riccati) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/masses_riccati.toml"
                )),
                "OUT_DIR/bench-models/masses_riccati.toml",
            ),
            (ProblemId::CrazyflieT10, Factorization::Schur) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/crazyflie_schur.toml"
                )),
                "OUT_DIR/bench-models/crazyflie_schur.toml",
            ),
            (ProblemId::CrazyflieT10, Factorization::Riccati) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/crazyflie_riccati.toml"
                )),
                "OUT_DIR/bench-models/crazyflie_riccati.toml",
            ),
            (ProblemId::CrazyflieT20, Factorization::Schur) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/crazyflie_t20_schur.toml"
                )),
                "OUT_DIR/bench-models/crazyflie_t20_schur.toml",
            ),
            (ProblemId::CrazyflieT20, Factorization::Riccati) => (
                include_str!(concat!(
                    env!("OUT_DIR"),
                    "/bench-models/crazyflie_t20_riccati.toml"
                )),
                "OUT_DIR/bench-models/crazyflie_t20_riccati.toml",
            ),
            _ => return None,
        })
    }

    /// The solver description of the spec's variant with factorisation `f`,
    /// or why there is none (the Schur complement on a singular Phi).
    pub fn describe_variant(self, f: Factorization) -> Result<Program, String> {
        let (text, file) = self.variant_spec(f).ok_or_else(|| {
            format!(
                "{}: the bench derives `{}` variants of the shipped specs only",
                self.key(),
                f.name()
            )
        })?;
        Ok(pipeline::parse(text, file, Default::default())
            .map_err(|e| e.to_string())?
            .program)
    }

    /// The factorisation `auto` picks for the spec as it is.
    pub fn auto_factorization(self) -> Result<Factorization, String> {
        let (text, file) = self.spec();
        Ok(pipeline::parse(text, file, Default::default())
            .map_err(|e| e.to_string())?
            .program
            .factorization)
    }

    /// The validated problem (the one its generated modules were built from).
    pub fn load(self) -> Result<Problem, String> {
        let (text, file) = self.spec();
        let problem = fastmpc_codegen::spec::parse(text, file).map_err(|e| e.to_string())?;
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
