//! The simulated vehicle: the continuous AR.Drone model (paper eq. 12) per
//! axis, integrated by RK4 far below the control period, with input
//! saturation, a constant disturbance and model mismatch; and the position
//! sensor (the paper's Vicon) with Gaussian noise from a seeded RNG.

use fastmpc_control::Vec2;
use fastmpc_control::vehicle::AxisDynamics;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::scenario::Disturbance;

/// True state `(p, v, a)` of both axes and what acts on them.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub dynamics: AxisDynamics,
    pub disturbance: Disturbance,
    /// `[axis][p, v, a]`.
    pub state: [[f64; 3]; 2],
}

impl Vehicle {
    /// At rest at `position`.
    pub fn new(position: Vec2, dynamics: AxisDynamics, disturbance: Disturbance) -> Vehicle {
        Vehicle {
            dynamics,
            disturbance,
            state: [[position.x, 0.0, 0.0], [position.y, 0.0, 0.0]],
        }
    }

    pub fn position(&self) -> Vec2 {
        Vec2::new(self.state[0][0], self.state[1][0])
    }

    /// Velocity over the ground, `p'` (the vehicle's own plus the wind).
    pub fn ground_velocity(&self) -> Vec2 {
        Vec2::new(
            self.state[0][1] + self.disturbance.wind.x,
            self.state[1][1] + self.disturbance.wind.y,
        )
    }

    fn derivative(&self, axis: usize, s: &[f64; 3], u: f64) -> [f64; 3] {
        let d = &self.disturbance;
        let gain = AxisDynamics {
            gain: self.dynamics.gain * (1.0 + d.gain_error),
            ..self.dynamics
        };
        [
            s[1] + d.wind.get(axis),
            s[2] + d.acceleration.get(axis),
            gain.jerk(s[1], s[2], u),
        ]
    }

    /// Advance by `dt` with the commanded inputs held (saturated first).
    pub fn step(&mut self, command: Vec2, dt: f64) {
        let limit = self.dynamics.saturation;
        for axis in 0..2 {
            let u = command.get(axis).clamp(-limit, limit);
            let s = self.state[axis];
            let add = |s: &[f64; 3], k: &[f64; 3], h: f64| {
                [s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2]]
            };
            let k1 = self.derivative(axis, &s, u);
            let k2 = self.derivative(axis, &add(&s, &k1, dt / 2.0), u);
            let k3 = self.derivative(axis, &add(&s, &k2, dt / 2.0), u);
            let k4 = self.derivative(axis, &add(&s, &k3, dt), u);
            for i in 0..3 {
                self.state[axis][i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
}

/// Position fixes with independent Gaussian noise on each axis.
#[derive(Debug, Clone)]
pub struct PositionSensor {
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
}

impl PositionSensor {
    pub fn new(std_m: f64, seed: u64) -> PositionSensor {
        PositionSensor {
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise: (std_m > 0.0)
                .then(|| Normal::new(0.0, std_m).expect("a finite, positive deviation")),
        }
    }

    pub fn measure(&mut self, truth: Vec2) -> Vec2 {
        match &self.noise {
            Some(n) => Vec2::new(
                truth.x + n.sample(&mut self.rng),
                truth.y + n.sample(&mut self.rng),
            ),
            None => truth,
        }
    }
}
