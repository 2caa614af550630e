//! The desired position along the wall and the desired contact force over
//! time (Section 5: `r_pd(t) = 0.35 - 0.25 sin(0.5 pi t)`, 10 N).

use std::f64::consts::TAU;

use nalgebra::{SVector, Vector1};
use serde::{Deserialize, Serialize};

use crate::config_error::{check, ConfigError};
use crate::spline::CubicSpline;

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

/// How the desired contact force runs over time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceProfile {
    /// `lambda_d = force_n` (the paper's).
    #[default]
    Constant,
    /// From 0 to `force_n` over `force_ramp_s`, then constant.
    Ramp,
    /// `force_n + force_amplitude_n sin(2 pi force_frequency_hz t)`.
    Sine,
    /// Piecewise constant: `force_n` until the first of `force_steps`
    /// (`[t_s, force_n]` pairs in time order), then each step's force.
    Steps,
}

/// The shape of the desired path on the surface (`[trajectory] path`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathShape {
    /// The paper's sine along the surface (eq. 55). The default.
    #[default]
    Sine,
    /// A circle of radius `amplitude_m` in the surface's plane through the
    /// start, at `frequency_hz` (a spatial arm: two in-plane coordinates).
    Circle,
}

/// Most position columns of a waypoints file (`r_pd_m` to `r_pd_8`).
pub const MAX_WAYPOINT_COLUMNS: usize = 8;

/// Most entries of `trajectory.force_steps`.
pub const MAX_FORCE_STEPS: usize = 64;

/// `r_pd(t) = offset - amplitude sin(2 pi frequency t)`, and `lambda_d` by
/// [`ForceProfile`]. The paper's values are the [`Default`]: offset 0.35 m,
/// amplitude 0.25 m, 0.25 Hz (`0.5 pi` rad/s), a constant 10 N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineTrajectory {
    /// The path's shape: `sine` (default) or `circle` (a spatial URDF arm
    /// only).
    pub path: PathShape,
    /// Offset of the position along the wall in m (the five-bar; a URDF
    /// arm's path starts where the robot starts).
    pub offset_m: f64,
    /// Amplitude in m.
    pub amplitude_m: f64,
    /// Frequency in Hz.
    pub frequency_hz: f64,
    /// Desired contact force `lambda_d` in N (see docs/REPRODUCTION.md for
    /// the sign convention); the ramp's end and the sine's mean.
    pub force_n: f64,
    /// `constant` (default), `ramp` or `sine`.
    pub force_profile: ForceProfile,
    /// Ramp: seconds from 0 N to `force_n`. Default 1.
    pub force_ramp_s: f64,
    /// Sine: amplitude, N. Default 0.
    pub force_amplitude_n: f64,
    /// Sine: frequency, Hz. Default 0.
    pub force_frequency_hz: f64,
    /// Steps: `[t_s, force_n]` pairs in time order, at most
    /// [`MAX_FORCE_STEPS`]. Default none.
    pub force_steps: Vec<[f64; 2]>,
    /// A CSV file of waypoints (header `t_s,r_pd_m`) for the position
    /// instead of the sine: a natural cubic spline through them, position,
    /// velocity and acceleration continuous; held at the last waypoint
    /// after it. A URDF arm's file may have more columns, `r_pd_2` up to
    /// `r_pd_P` (header `t_s,r_pd_m,r_pd_2,...`): the displacements of its
    /// further free coordinates from the start (m in the surface's plane,
    /// rad for the tool's orientation; docs/ROBOTS.md). A relative path is
    /// read from the directory of the configuration file that names it.
    /// Default none.
    pub waypoints_csv: Option<String>,
    /// The spline of `waypoints_csv`'s `r_pd_m`, once loaded
    /// ([`SineTrajectory::load_waypoints`]).
    #[serde(skip)]
    pub waypoints: Option<CubicSpline>,
    /// The splines of its further columns, `r_pd_2` onwards.
    #[serde(skip)]
    pub waypoints_more: Vec<CubicSpline>,
}

impl Default for SineTrajectory {
    fn default() -> Self {
        Self {
            path: PathShape::Sine,
            offset_m: 0.35,
            amplitude_m: 0.25,
            frequency_hz: 0.25,
            force_n: 10.0,
            force_profile: ForceProfile::Constant,
            force_ramp_s: 1.0,
            force_amplitude_n: 0.0,
            force_frequency_hz: 0.0,
            force_steps: Vec::new(),
            waypoints_csv: None,
            waypoints: None,
            waypoints_more: Vec::new(),
        }
    }
}

impl SineTrajectory {
    /// Refuses a path that needs two in-plane coordinates (`circle`) for a
    /// robot that moves along a line (the five-bar).
    pub fn require_line(&self) -> Result<(), ConfigError> {
        check(
            "trajectory.path",
            "\"circle\"",
            self.path == PathShape::Sine,
            "needs two in-plane coordinates (a spatial URDF arm); the five-bar runs along a line",
        )?;
        self.require_waypoint_columns(1)
    }

    /// Refuses a waypoints file with more position columns than the robot
    /// has free coordinates (`free`: 1 for the five-bar, `P` for a URDF
    /// arm).
    pub fn require_waypoint_columns(&self, free: usize) -> Result<(), ConfigError> {
        let columns = self.waypoint_coordinates();
        check(
            "trajectory.waypoints_csv",
            format!("\"{}\"", self.waypoints_csv.as_deref().unwrap_or_default()),
            columns <= free,
            &format!(
                "has {columns} position columns; this robot has {free} free coordinate{} \
                 (r_pd_m{})",
                if free == 1 { "" } else { "s" },
                if free > 1 {
                    format!(" to r_pd_{free}")
                } else {
                    String::new()
                }
            ),
        )
    }

    /// Checks `[trajectory]` against the sample period `sample_period_s`
    /// (its frequencies below Nyquist).
    pub fn validate(&self, sample_period_s: f64) -> Result<(), ConfigError> {
        let t = self;
        check(
            "trajectory.offset_m",
            t.offset_m,
            t.offset_m.is_finite(),
            "must be finite",
        )?;
        check(
            "trajectory.amplitude_m",
            t.amplitude_m,
            t.amplitude_m >= 0.0 && t.amplitude_m.is_finite(),
            "must be >= 0",
        )?;
        check(
            "trajectory.frequency_hz",
            t.frequency_hz,
            t.frequency_hz >= 0.0 && t.frequency_hz < 0.5 / sample_period_s,
            "must be in [0, Nyquist)",
        )?;
        check(
            "trajectory.force_n",
            t.force_n,
            t.force_n.is_finite(),
            "must be finite",
        )?;
        check(
            "trajectory.force_ramp_s",
            t.force_ramp_s,
            t.force_ramp_s > 0.0 && t.force_ramp_s.is_finite(),
            "must be > 0",
        )?;
        check(
            "trajectory.force_amplitude_n",
            t.force_amplitude_n,
            t.force_amplitude_n.is_finite(),
            "must be finite",
        )?;
        check(
            "trajectory.force_frequency_hz",
            t.force_frequency_hz,
            t.force_frequency_hz >= 0.0 && t.force_frequency_hz < 0.5 / sample_period_s,
            "must be in [0, Nyquist)",
        )?;
        let steps = &t.force_steps;
        check(
            "trajectory.force_steps",
            format!("{steps:?}"),
            steps.len() <= crate::trajectory::MAX_FORCE_STEPS
                && steps.iter().all(|[at, f]| at.is_finite() && f.is_finite())
                && steps.windows(2).all(|w| w[0][0] <= w[1][0]),
            &format!(
                "must be at most {} finite [t_s, force_n] pairs in time order",
                crate::trajectory::MAX_FORCE_STEPS
            ),
        )
    }

    /// The desired values at time `t_s` (analytic derivatives).
    #[inline]
    pub fn at(&self, t_s: f64) -> Desired<1, 1> {
        if let Some(spline) = &self.waypoints {
            let (r, dr, ddr) = spline.eval(t_s);
            return Desired {
                r_pd: Vector1::new(r),
                dr_pd: Vector1::new(dr),
                ddr_pd: Vector1::new(ddr),
                lambda_d: Vector1::new(self.force_at(t_s)),
            };
        }
        let w = TAU * self.frequency_hz;
        let (sin, cos) = (w * t_s).sin_cos();
        Desired {
            r_pd: Vector1::new(self.offset_m - self.amplitude_m * sin),
            dr_pd: Vector1::new(-self.amplitude_m * w * cos),
            ddr_pd: Vector1::new(self.amplitude_m * w * w * sin),
            lambda_d: Vector1::new(self.force_at(t_s)),
        }
    }

    /// Reads `waypoints_csv` (if set) and builds its spline. Not real-time:
    /// it reads a file; called when a configuration is loaded.
    pub fn load_waypoints(&mut self) -> Result<(), ConfigError> {
        let Some(path) = self.waypoints_csv.clone() else {
            self.waypoints = None;
            self.waypoints_more.clear();
            return Ok(());
        };
        let bad = |why: String| ConfigError::OutOfRange {
            key: "trajectory.waypoints_csv",
            value: format!("\"{path}\""),
            expected: why,
        };
        let text =
            std::fs::read_to_string(&path).map_err(|e| bad(format!("cannot be read: {e}")))?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let header: Vec<String> = match lines.next() {
            Some((_, header)) => header.split(',').map(|f| f.trim().to_owned()).collect(),
            None => Vec::new(),
        };
        let columns = header.len().saturating_sub(1);
        let expected: Vec<String> = std::iter::once("t_s".to_owned())
            .chain(std::iter::once("r_pd_m".to_owned()))
            .chain((2..=columns).map(|k| format!("r_pd_{k}")))
            .collect();
        if columns == 0 || header != expected || columns > MAX_WAYPOINT_COLUMNS {
            return Err(bad(format!(
                "must start with the header `t_s,r_pd_m` (a URDF arm's file may go on with \
                 `,r_pd_2` up to `,r_pd_{MAX_WAYPOINT_COLUMNS}`), found `{}`",
                header.join(",")
            )));
        }
        let mut points: Vec<Vec<(f64, f64)>> = vec![Vec::new(); columns];
        for (i, line) in lines {
            let fields: Vec<Option<f64>> = line
                .split(',')
                .map(|f| f.trim().parse::<f64>().ok())
                .collect();
            if fields.len() != columns + 1 || fields.iter().any(Option::is_none) {
                return Err(bad(format!(
                    "line {}: expected `{}`, found `{line}`",
                    i + 1,
                    header.join(",")
                )));
            }
            let t = fields[0].unwrap_or_default();
            for (c, v) in fields[1..].iter().enumerate() {
                points[c].push((t, v.unwrap_or_default()));
            }
        }
        let mut splines = Vec::with_capacity(columns);
        for (c, p) in points.iter().enumerate() {
            splines.push(
                CubicSpline::new(p).map_err(|e| bad(format!("column {}: {e}", expected[c + 1])))?,
            );
        }
        self.waypoints_more = splines.split_off(1);
        self.waypoints = splines.pop();
        Ok(())
    }

    /// Columns of the waypoints file past `r_pd_m`: the further free
    /// coordinates it moves (0 without waypoints).
    pub fn waypoint_coordinates(&self) -> usize {
        self.waypoints
            .as_ref()
            .map_or(0, |_| 1 + self.waypoints_more.len())
    }

    /// The desired contact force at `t_s`, N.
    #[inline]
    pub fn force_at(&self, t_s: f64) -> f64 {
        match self.force_profile {
            ForceProfile::Constant => self.force_n,
            ForceProfile::Ramp => self.force_n * (t_s / self.force_ramp_s).clamp(0.0, 1.0),
            ForceProfile::Sine => {
                self.force_n + self.force_amplitude_n * (TAU * self.force_frequency_hz * t_s).sin()
            }
            ForceProfile::Steps => self
                .force_steps
                .iter()
                .take_while(|[at, _]| *at <= t_s)
                .last()
                .map_or(self.force_n, |[_, f]| *f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_force_profile_runs_as_documented() {
        let mut t = SineTrajectory::default();
        assert_eq!(t.force_at(3.0), 10.0);
        t.force_profile = ForceProfile::Ramp;
        t.force_ramp_s = 2.0;
        assert_eq!(t.force_at(0.0), 0.0);
        assert_eq!(t.force_at(1.0), 5.0);
        assert_eq!(t.force_at(5.0), 10.0);
        t.force_profile = ForceProfile::Sine;
        t.force_amplitude_n = 2.0;
        t.force_frequency_hz = 0.5;
        assert!((t.force_at(0.5) - 12.0).abs() < 1e-12);
        assert!((t.force_at(1.5) - 8.0).abs() < 1e-12);
        assert_eq!(t.at(0.5).lambda_d[0], t.force_at(0.5));
        t.force_profile = ForceProfile::Steps;
        t.force_steps = vec![[2.0, 0.0], [4.0, 10.0]];
        assert_eq!(t.force_at(1.999), 10.0, "force_n before the first step");
        assert_eq!(t.force_at(2.0), 0.0);
        assert_eq!(t.force_at(3.0), 0.0);
        assert_eq!(t.force_at(4.5), 10.0);
    }
}
