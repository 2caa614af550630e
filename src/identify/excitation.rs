//! The motion `nncomp identify` drives along the wall: a sum of sines
//! (a multisine) about the start, faded in over the first second, bounded
//! in range and in speed, and checked against the plant's torque limit
//! with the controller's nominal model before anything moves.
//!
//! ```text
//! r_pd(t) = r_0 + w(t) sum_i a_i sin(2 pi f_i t + phi_i),   w = 3 u^2 - 2 u^3, u = min(t / 1 s, 1)
//! a_i = c / f_i   (equal speed in each component),  sum_i a_i <= range,  2 pi c n <= max speed
//! phi_i = -pi i (i - 1) / n   (Schroeder's phases: a low crest factor)
//! ```
//!
//! Four frequencies between 0.23 and 1.31 Hz, none a multiple of
//! another, so that position, speed and acceleration vary independently
//! over the run (what separates the four coefficients).

use nalgebra::{Vector1, Vector2};

use crate::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use crate::model::{ConstraintKinematics, RobotDynamics};

/// The multisine's frequencies, Hz.
pub const FREQUENCIES_HZ: [f64; 4] = [0.23, 0.51, 0.87, 1.31];
/// The fade-in, s.
pub const FADE_IN_S: f64 = 1.0;
/// Waypoint spacing of the CSV the controller follows, s.
pub const WAYPOINT_STEP_S: f64 = 0.01;

/// The exciting motion along the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Multisine {
    /// Centre (and start), m along the wall.
    pub centre_m: f64,
    /// `c` of `a_i = c / f_i`, m Hz.
    pub scale_m_hz: f64,
    /// Every frequency times this (1 for the five-bar; a URDF arm's free
    /// coordinates each have their own, [`COORDINATE_FACTORS`]).
    pub frequency_factor: f64,
}

/// The frequency factors of a URDF arm's free coordinates, first to last:
/// no two of the 20 frequencies they give coincide, so every coordinate
/// moves independently of the others.
pub const COORDINATE_FACTORS: [f64; 5] = [1.0, 1.19, 0.83, 1.41, 0.71];

impl Multisine {
    /// The largest multisine within `range_m` of `centre_m` and under
    /// `max_speed_m_s` (bounds of the sum of the components).
    pub fn bounded(centre_m: f64, range_m: f64, max_speed_m_s: f64) -> Self {
        Self::bounded_at(centre_m, range_m, max_speed_m_s, 1.0)
    }

    /// [`Self::bounded`] with every frequency times `factor` (a URDF arm's
    /// further coordinates; in rad and rad/s for an orientation).
    pub fn bounded_at(centre_m: f64, range_m: f64, max_speed_m_s: f64, factor: f64) -> Self {
        let n = FREQUENCIES_HZ.len() as f64;
        let by_speed = max_speed_m_s / (std::f64::consts::TAU * n);
        let by_range = range_m * factor / FREQUENCIES_HZ.iter().map(|f| 1.0 / f).sum::<f64>();
        Self {
            centre_m,
            scale_m_hz: by_speed.min(by_range),
            frequency_factor: factor,
        }
    }

    /// `r_pd(t)`, m.
    pub fn position(&self, t_s: f64) -> f64 {
        let u = (t_s / FADE_IN_S).clamp(0.0, 1.0);
        let fade = u * u * (3.0 - 2.0 * u);
        let n = FREQUENCIES_HZ.len() as f64;
        let sum: f64 = FREQUENCIES_HZ
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let phase = -std::f64::consts::PI * (i * (i + 1)) as f64 / n;
                let f = f * self.frequency_factor;
                self.scale_m_hz / f * (std::f64::consts::TAU * f * t_s + phase).sin()
            })
            .sum();
        self.centre_m + fade * sum
    }

    /// The waypoints CSV (`t_s,r_pd_m`) over `duration_s`.
    pub fn waypoints_csv(&self, duration_s: f64) -> String {
        let steps = (duration_s / WAYPOINT_STEP_S).ceil() as usize;
        let mut text = String::from("t_s,r_pd_m\n");
        for k in 0..=steps {
            let t = k as f64 * WAYPOINT_STEP_S;
            text.push_str(&format!("{t:.6},{:.12}\n", self.position(t)));
        }
        text
    }
}

/// Where the motion cannot be followed, before it is tried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExcitationError {
    /// A position off the reachable wall.
    #[error("the motion leaves the reachable wall at t = {t_s:.3} s (r_pd = {r_m:.4} m); narrow --range-m")]
    Unreachable {
        /// When.
        t_s: f64,
        /// Where.
        r_m: f64,
    },
    /// The nominal model needs more torque than the plant accepts.
    #[error("the nominal model needs {needed_nm:.1} N m at t = {t_s:.3} s for this motion and the {force_n} N force, over {share}% of plant.torque_limit_nm = {limit_nm} N m; lower --max-speed or --range-m")]
    TooMuchTorque {
        /// The largest needed.
        needed_nm: f64,
        /// When.
        t_s: f64,
        /// The contact force commanded.
        force_n: f64,
        /// The percentage of the limit allowed.
        share: u32,
        /// The plant's limit.
        limit_nm: f64,
    },
}

/// Share of the plant's torque limit the nominal model may need.
pub const TORQUE_SHARE: f64 = 0.6;

/// Walks the motion every 5 ms: each position must be reachable on the
/// wall, and the nominal model's torque (eqs. 1, 43-44: `M q'' + C q'`
/// minus `J^T lambda_d` pressing with `force_n`) at most
/// [`TORQUE_SHARE`] of `torque_limit_nm`. Returns the largest torque.
pub fn check(
    motion: &Multisine,
    duration_s: f64,
    kinematics: &FiveBarKinematics,
    nominal: &FiveBarDynamics,
    force_n: f64,
    torque_limit_nm: f64,
) -> Result<f64, ExcitationError> {
    let h = 0.005;
    let joints = |t: f64| {
        let r = motion.position(t);
        kinematics
            .inverse_kinematics_on_constraint(&Vector1::new(r))
            .ok_or(ExcitationError::Unreachable { t_s: t, r_m: r })
    };
    let mut largest = 0.0_f64;
    let steps = (duration_s / h).ceil() as usize;
    for k in 0..=steps {
        let t = k as f64 * h;
        let (before, now, after) = (joints((t - h).max(0.0))?, joints(t)?, joints(t + h)?);
        let dq: Vector2<f64> = (after - before) / (2.0 * h);
        let ddq: Vector2<f64> = (after - 2.0 * now + before) / (h * h);
        let j = kinematics.constraint_jacobian(&now);
        let tau = nominal.inertia(&now) * ddq + nominal.coriolis(&now, &dq) * dq
            - j.transpose() * Vector1::new(force_n);
        let peak = tau.amax();
        if peak > TORQUE_SHARE * torque_limit_nm {
            return Err(ExcitationError::TooMuchTorque {
                needed_nm: peak,
                t_s: t,
                force_n,
                share: (TORQUE_SHARE * 100.0).round() as u32,
                limit_nm: torque_limit_nm,
            });
        }
        largest = largest.max(peak);
    }
    Ok(largest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motion_starts_at_rest_at_its_centre_and_keeps_its_bounds() {
        let m = Multisine::bounded(0.35, 0.12, 0.3);
        assert_eq!(m.position(0.0), 0.35);
        let h = 1e-4;
        assert!((m.position(h) - 0.35).abs() < 1e-6, "no jump at the start");
        let mut widest = 0.0_f64;
        let mut fastest = 0.0_f64;
        for k in 0..120_000 {
            let t = k as f64 * h;
            widest = widest.max((m.position(t) - 0.35).abs());
            fastest = fastest.max(((m.position(t + h) - m.position(t)) / h).abs());
        }
        assert!(widest <= 0.12 + 1e-9, "{widest}");
        assert!(fastest <= 0.3 * 1.01, "{fastest}");
        assert!(widest > 0.03, "it moves: {widest}");
    }

    #[test]
    fn a_motion_off_the_wall_or_over_the_torque_limit_is_refused_before_it_runs() {
        let k = FiveBarKinematics::PAPER;
        let nominal = FiveBarDynamics::NOMINAL_CASE1;
        let fine = Multisine::bounded(0.35, 0.12, 0.3);
        assert!(check(&fine, 12.0, &k, &nominal, 10.0, 50.0).is_ok());
        let off = Multisine::bounded(0.35, 1.5, 5.0);
        assert!(matches!(
            check(&off, 12.0, &k, &nominal, 10.0, 1e9),
            Err(ExcitationError::Unreachable { .. })
        ));
        assert!(matches!(
            check(&fine, 12.0, &k, &nominal, 10.0, 1.0),
            Err(ExcitationError::TooMuchTorque { .. })
        ));
    }
}
