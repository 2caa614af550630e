//! The exciting motion of a URDF arm: every free coordinate at once, each
//! a multisine of its own frequencies about the start, written as the
//! waypoints (one column per free coordinate) the controller follows.

use super::super::excitation::{Multisine, COORDINATE_FACTORS, FREQUENCIES_HZ, WAYPOINT_STEP_S};
use crate::identify::IdentifyRequest;
use crate::model::constrained_arm::ArmCase;

/// The exciting motion of an arm: a multisine on each free coordinate
/// about the start, with frequencies of its own ([`COORDINATE_FACTORS`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMotion {
    /// One per free coordinate, first to last; displacements (centre 0).
    pub coordinates: Vec<Multisine>,
    /// How many of them are positions in the surface's plane (m): 1 for a
    /// planar arm, 2 for a spatial one; the rest are angles (rad).
    pub positional: usize,
}

impl ArmMotion {
    /// The motion of an arm of `case` with `free` coordinates: positions
    /// within `range_m` and `max_speed_m_s`, angles within `range_rad` and
    /// `max_rate_rad_s` (bounds of each coordinate's sum of sines).
    pub fn bounded(case: ArmCase, free: usize, req: &IdentifyRequest) -> Self {
        let positional = match case {
            ArmCase::Planar => 1,
            ArmCase::Spatial => 2,
        }
        .min(free);
        let coordinates = (0..free)
            .map(|k| {
                let factor = COORDINATE_FACTORS[k % COORDINATE_FACTORS.len()];
                if k < positional {
                    Multisine::bounded_at(0.0, req.range_m, req.max_speed_m_s, factor)
                } else {
                    Multisine::bounded_at(0.0, req.range_rad, req.max_rate_rad_s, factor)
                }
            })
            .collect();
        Self {
            coordinates,
            positional,
        }
    }

    /// The waypoints CSV (`t_s,r_pd_m,r_pd_2,...`, the displacements from
    /// the start) over `duration_s`.
    pub fn waypoints_csv(&self, duration_s: f64) -> String {
        let step = WAYPOINT_STEP_S;
        let mut text = String::from("t_s,r_pd_m");
        for k in 2..=self.coordinates.len() {
            text.push_str(&format!(",r_pd_{k}"));
        }
        text.push('\n');
        let steps = (duration_s / step).ceil() as usize;
        for i in 0..=steps {
            let t = i as f64 * step;
            text.push_str(&format!("{t:.6}"));
            for c in &self.coordinates {
                text.push_str(&format!(",{:.12}", c.position(t)));
            }
            text.push('\n');
        }
        text
    }

    /// The frequencies it moves at, Hz (for the report).
    pub fn frequencies_hz(&self) -> Vec<Vec<f64>> {
        self.coordinates
            .iter()
            .map(|c| {
                FREQUENCIES_HZ
                    .iter()
                    .map(|f| f * c.frequency_factor)
                    .collect()
            })
            .collect()
    }
}
