//! The disturbance estimate `w` of the MPC's model `x+ = A x + B du + w`,
//! from the prediction error (paper section III, ref. 21): the state estimate
//! now minus what the model predicted for now from the previous state
//! estimate and the input change applied, optionally low-pass filtered.
//!
//! Components whose row of `A` is a unit row (`x_i+ = x_i + B_i du`: the
//! applied input held in the state of the input-rate form) are known exactly
//! and kept at zero; that also keeps eq. 10 consistent, whose row for them
//! reads `0 = w_i`.

use crate::math::clamp;

/// First-order low-pass estimate of `w`. A prediction error that is not
/// finite (or would make `w` so) is skipped: `w` keeps its last value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisturbanceEstimator<const NX: usize> {
    w: [f64; NX],
    /// Weight of a new prediction error, in (0, 1]; 1 means no filtering.
    filter: f64,
    /// Off: `w` stays zero.
    pub enabled: bool,
    exact: [bool; NX],
}

impl<const NX: usize> DisturbanceEstimator<NX> {
    /// `filter` is limited to (0, 1] (NaN becomes 1, no filtering); the
    /// controllers refuse a value outside it before they get here.
    pub fn new(a: &[[f64; NX]; NX], filter: f64, enabled: bool) -> Self {
        let filter = if filter.is_nan() {
            1.0
        } else {
            clamp(filter, f64::MIN_POSITIVE, 1.0)
        };
        let exact =
            core::array::from_fn(|i| (0..NX).all(|j| a[i][j] == if i == j { 1.0 } else { 0.0 }));
        DisturbanceEstimator {
            w: [0.0; NX],
            filter,
            enabled,
            exact,
        }
    }

    /// Fold in one prediction error `measured - predicted` (prediction without `w`).
    pub fn update(&mut self, measured: &[f64; NX], predicted: &[f64; NX]) -> [f64; NX] {
        if self.enabled {
            for i in 0..NX {
                let raw = if self.exact[i] {
                    0.0
                } else {
                    measured[i] - predicted[i]
                };
                let next = self.w[i] + self.filter * (raw - self.w[i]);
                if next.is_finite() {
                    self.w[i] = next;
                }
            }
        }
        self.w
    }

    pub fn estimate(&self) -> [f64; NX] {
        self.w
    }

    pub fn reset(&mut self) {
        self.w = [0.0; NX];
    }
}
