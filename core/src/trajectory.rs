//! The desired position along the wall and the desired contact force over
//! time (Section 5: `r_pd(t) = 0.35 - 0.25 sin(0.5 pi t)`, 10 N).

use std::f64::consts::TAU;

use nalgebra::{SVector, Vector1};
use serde::{Deserialize, Serialize};

/// Desired task position, its first two derivatives and the desired contact
/// force at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Desired<const P: usize, const M: usize> {
    /// `r_pd` in m.
    pub r_pd: SVector<f64, P>,
    /// `r_pd'` in m/s.
    pub dr_pd: SVector<f64, P>,
    /// `r_pd''` in m/s^2.
    pub ddr_pd: SVector<f64, P>,
    /// `lambda_d` in N.
    pub lambda_d: SVector<f64, M>,
}

/// `r_pd(t) = offset - amplitude sin(2 pi frequency t)`, constant
/// `lambda_d = force`. The paper's values are the [`Default`]: offset 0.35 m,
/// amplitude 0.25 m, 0.25 Hz (`0.5 pi` rad/s), 10 N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineTrajectory {
    /// Offset of the position along the wall in m.
    pub offset_m: f64,
    /// Amplitude in m.
    pub amplitude_m: f64,
    /// Frequency in Hz.
    pub frequency_hz: f64,
    /// Desired contact force `lambda_d` in N (see docs/REPRODUCTION.md for
    /// the sign convention).
    pub force_n: f64,
}

impl Default for SineTrajectory {
    fn default() -> Self {
        Self {
            offset_m: 0.35,
            amplitude_m: 0.25,
            frequency_hz: 0.25,
            force_n: 10.0,
        }
    }
}

impl SineTrajectory {
    /// The desired values at time `t_s` (analytic derivatives).
    #[inline]
    pub fn at(&self, t_s: f64) -> Desired<1, 1> {
        let w = TAU * self.frequency_hz;
        let (sin, cos) = (w * t_s).sin_cos();
        Desired {
            r_pd: Vector1::new(self.offset_m - self.amplitude_m * sin),
            dr_pd: Vector1::new(-self.amplitude_m * w * cos),
            ddr_pd: Vector1::new(self.amplitude_m * w * w * sin),
            lambda_d: Vector1::new(self.force_n),
        }
    }
}
