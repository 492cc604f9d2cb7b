//! The vehicle's lateral dynamics per axis (paper eq. 12): the velocity
//! responds to the input as `G(s) = gain / (t2 s^2 + t1 s + 1)`.
//! States `(p, v, a)`, `a = dv/dt`:
//! `p' = v`, `v' = a`, `a' = (gain u - v - t1 a) / t2`.

/// One axis's transfer-function coefficients and input limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisDynamics {
    pub gain: f64,
    /// Coefficient of `s`.
    pub t1: f64,
    /// Coefficient of `s^2`.
    pub t2: f64,
    /// The input saturates at `+-saturation`.
    pub saturation: f64,
}

impl AxisDynamics {
    /// The AR.Drone as identified in the paper (eq. 12; saturation 0.37).
    pub const AR_DRONE: AxisDynamics = AxisDynamics {
        gain: 12.0,
        t1: 2.0,
        t2: 0.35,
        saturation: 0.37,
    };

    /// `da/dt` for state `(v, a)` and (already saturated) input `u`.
    pub fn jerk(&self, v: f64, a: f64, u: f64) -> f64 {
        (self.gain * u - v - self.t1 * a) / self.t2
    }
}
