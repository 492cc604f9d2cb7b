//! What the firmware flies: a simulated Crazyflie (the plant), its flight
//! plan, and the controller that calls the generated solver once a period.
//! Nothing here touches the hardware, so a host program can fly the same
//! flight (the fastmpc repository's test does, and compares).

use super::mpc::{self, A, B, NU, NX, NY, Params, Solver, Status};

/// Control periods flown: 10 s at 20 Hz.
pub const STEPS: u32 = 200;

/// The position setpoint (x, y, z in m, from the start) at `step`: a move
/// of about a metre, then another.
pub fn setpoint(step: u32) -> [f32; NY] {
    if step < STEPS / 2 {
        [1.0, -0.5, 0.5]
    } else {
        [0.0, 0.5, 1.0]
    }
}

/// The motors give this fraction of the thrust the model assumes, so the
/// loop flies a plant that is not exactly its model.
const THRUST_FRACTION: f32 = 0.9;

/// The simulated quadrotor: the spec's hover linearisation (its A and B,
/// sampled at the control period), with weaker motors. On a real board the
/// state comes from the estimator instead.
pub struct Plant {
    /// x, y, z, rx, ry, rz, vx, vy, vz, wx, wy, wz (the spec's states).
    pub state: [f32; NX],
}

impl Plant {
    /// Hovering at the origin.
    pub const fn new() -> Plant {
        Plant { state: [0.0; NX] }
    }

    /// One control period with the motor commands `u` (relative to hover).
    pub fn advance(&mut self, u: &[f32; NU]) {
        let x = self.state;
        for (i, next) in self.state.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..NX {
                acc += A[i][j] * x[j];
            }
            for j in 0..NU {
                acc += THRUST_FRACTION * B[i][j] * u[j];
            }
            *next = acc;
        }
    }

    /// The position (x, y, z).
    pub fn position(&self) -> [f32; NY] {
        [self.state[0], self.state[1], self.state[2]]
    }
}

/// The MPC: the solver's workspace (which keeps the warm start between
/// periods) and its parameters.
pub struct Controller {
    solver: Solver,
    params: Params,
}

impl Controller {
    pub const fn new() -> Controller {
        Controller {
            solver: Solver::new(),
            params: Params::zeroed(),
        }
    }

    /// Parameters of the next solve: the measured state, no disturbance
    /// estimate, and the target state of `setpoint` (eq. 10).
    pub fn prepare(&mut self, state: &[f32; NX], setpoint: &[f32; NY]) -> &Params {
        self.params.x0 = *state;
        self.params.w = [0.0; NX];
        self.params.target = mpc::target_state(setpoint, &self.params.w);
        &self.params
    }

    /// One solve (the solver's K Newton iterations) and the motor commands
    /// to apply: the plan's first input when the status allows it
    /// (`Ok` or `PrimalResidual`), else hover (and the solver has cleared
    /// its warm start where the code says so).
    pub fn solve(&mut self) -> (Status, [f32; NU]) {
        let status = self.solver.solve(&self.params);
        let u = if status.is_good() {
            self.solver.first_input()
        } else {
            [0.0; NU]
        };
        (status, u)
    }
}
