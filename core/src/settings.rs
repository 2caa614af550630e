//! What both sides share of an experiment's configuration: the `[run]`
//! section, the error type every section reports with, and the range checks
//! of the shared sections (`[robot]`, `[surface]`, `[trajectory]`) and of the types both
//! sides use (dynamics coefficients, real-time settings).
//!
//! Each side owns its own section: `nncomp_plant::settings` has `[plant]`,
//! `nncomp_controller::settings` has `[controller]`. Each validates itself
//! against the [`RunConfig`]; the tool on top composes the whole file. Every
//! struct rejects unknown keys, and every missing key takes the value of
//! [`Default`].

use serde::{Deserialize, Serialize};

use crate::model::five_bar::{ElbowBranch, FiveBarDynamics, FiveBarKinematics};
use crate::model::surface::SurfaceConfig;
use crate::rt::process::RealtimeConfig;

pub use crate::config_error::{check, ConfigError};

/// `[run]`: duration, sampling and logging.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Simulated duration in s. Default 12 (the paper's figures). Range
    /// (0, 3600], or `inf`: run until stopped (the daemons and `nncomp run`;
    /// not `nncomp sim`, `--csv` or `--plot`, which keep every sample in
    /// memory allocated before the run).
    pub duration_s: f64,
    /// Sample period `T` of the controller and of the plant's zero-order hold
    /// in s. Default 0.001. Range [1e-5, 0.1].
    pub sample_period_s: f64,
    /// Log filter of the daemons when `RUST_LOG` is not set, in `RUST_LOG`
    /// syntax (`info`, `warn`, `nncomp=debug,iceoryx2=warn`). Default `info`.
    pub log_level: String,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration_s: 12.0,
            sample_period_s: 0.001,
            log_level: "info".to_owned(),
        }
    }
}

impl RunConfig {
    /// The sample period in ns.
    pub fn period_ns(&self) -> u64 {
        (self.sample_period_s * 1e9).round() as u64
    }

    /// Number of control cycles of the run; `u64::MAX` for a run until
    /// stopped (`duration_s = inf`).
    pub fn cycle_count(&self) -> u64 {
        if self.duration_s.is_finite() {
            (self.duration_s / self.sample_period_s).round() as u64
        } else {
            u64::MAX
        }
    }

    /// Refuses a run until stopped (`duration_s = inf`) where it cannot
    /// be: `nncomp sim` (which runs to its duration), `--csv` and `--plot`
    /// (which keep every sample, in memory allocated before the run).
    /// `for_what` completes "must be finite for ...".
    pub fn require_finite_duration(&self, for_what: &str) -> Result<(), ConfigError> {
        let d = self.duration_s;
        if d.is_finite() {
            return Ok(());
        }
        Err(ConfigError::OutOfRange {
            key: "run.duration_s",
            value: d.to_string(),
            expected: format!("must be finite for {for_what}"),
        })
    }

    /// Checks that the error window starting at `window_from_s` falls inside
    /// the run.
    pub fn check_window(&self, window_from_s: f64) -> Result<(), ConfigError> {
        if window_from_s >= 0.0 && window_from_s < self.duration_s {
            Ok(())
        } else {
            Err(ConfigError::Window {
                from: window_from_s,
                duration: self.duration_s,
            })
        }
    }

    /// Checks the ranges of `[run]` (the log filter's syntax is checked by
    /// the command lines that install it).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            "run.duration_s",
            self.duration_s,
            self.duration_s > 0.0
                && (self.duration_s <= 3600.0 || self.duration_s == f64::INFINITY),
            "must be in (0, 3600], or inf to run until stopped",
        )?;
        check(
            "run.sample_period_s",
            self.sample_period_s,
            (1e-5..=0.1).contains(&self.sample_period_s),
            "must be in [1e-5, 0.1]",
        )
    }
}

/// Which robot `[robot]` describes (`model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotModel {
    /// The paper's five-bar, in closed form (eqs. 43-48). The default.
    #[default]
    FiveBar,
    /// A serial arm from its URDF (`urdf`, `tool_link`, ...): in
    /// `nncomp sim` and through both processes (docs/ROBOTS.md).
    Urdf,
}

/// Which orientation a URDF arm's tool holds (`[robot] tool_orientation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ToolOrientation {
    /// Facing the surface: the tool's approach axis along `-normal` (a
    /// spatial arm's tool z axis, a planar arm's tool x axis), the start
    /// found from `home_q_rad` by inverse kinematics. The default.
    #[default]
    Normal,
    /// The tool's orientation at `home_q_rad`, as it is.
    Home,
}

/// `[robot]`: the robot both sides know the kinematics of exactly. The
/// surface it presses on is `[surface]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Which robot. Default `five-bar`.
    pub model: RobotModel,
    /// Five-bar: first link length `l1` in m. Default 0.4 (the paper).
    pub link1_m: f64,
    /// Five-bar: second link length `l2` in m. Default 0.61 (the paper).
    pub link2_m: f64,
    /// Five-bar: inverse-kinematics branch. Default `up`.
    pub elbow: ElbowBranch,
    /// URDF: the file. A relative path is read from the directory of the
    /// configuration file that names it; `builtin:<name>` is a robot
    /// shipped in the binary (`builtin:ur5`, `builtin:planar3`: the files
    /// of `presets/robots/`).
    pub urdf: String,
    /// URDF: the fixed base's link; empty: the URDF's root link.
    pub base_link: String,
    /// URDF: the link that carries the tool.
    pub tool_link: String,
    /// URDF: the tool point in the tool link's frame, m. Default 0.
    pub tool_offset_m: [f64; 3],
    /// Gravity in the base frame, m/s^2. Default: `[0, 0, -9.81]` for a
    /// URDF arm; the five-bar's plane is horizontal and its closed form has
    /// no gravity term, so for it only 0 is accepted.
    pub gravity_m_s2: Option<[f64; 3]>,
    /// URDF: the home pose, rad (m for prismatic joints), one per joint:
    /// the start is found from it (at rest, on the surface, the tool as
    /// `tool_orientation` says).
    pub home_q_rad: Vec<f64>,
    /// URDF: the orientation the tool holds. Default `normal`.
    pub tool_orientation: ToolOrientation,
    /// Removed in favour of `[surface]`; refused with the replacement.
    #[serde(skip_serializing)]
    pub wall_x_m: Option<f64>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        let k = FiveBarKinematics::PAPER;
        Self {
            model: RobotModel::FiveBar,
            link1_m: k.link1_m,
            link2_m: k.link2_m,
            elbow: k.elbow,
            urdf: String::new(),
            base_link: String::new(),
            tool_link: String::new(),
            tool_offset_m: [0.0; 3],
            gravity_m_s2: None,
            home_q_rad: Vec::new(),
            tool_orientation: ToolOrientation::Normal,
            wall_x_m: None,
        }
    }
}

/// Checks `[robot]` and `[surface]` and builds the kinematics both sides
/// know exactly: the five-bar against the line the plane cuts from its
/// plane of motion.
pub fn robot_kinematics(
    robot: &RobotConfig,
    surface: &SurfaceConfig,
) -> Result<FiveBarKinematics, ConfigError> {
    if let Some(x) = robot.wall_x_m {
        return Err(ConfigError::OutOfRange {
            key: "robot.wall_x_m",
            value: x.to_string(),
            expected: format!(
                "is no longer read: the wall is `[surface]`, here `point_m = [{x}, 0.0, 0.0]` \
                 with `normal = [1.0, 0.0, 0.0]` (docs/CONTRACT.md \"Units, clocks and signs\")"
            ),
        });
    }
    check(
        "robot.model",
        "\"urdf\"",
        robot.model == RobotModel::FiveBar,
        "is not the five-bar: its closed-form kinematics are asked for here \
         (docs/ROBOTS.md says what a URDF arm runs in)",
    )?;
    if let Some(g) = robot.gravity_m_s2 {
        check(
            "robot.gravity_m_s2",
            format!("{g:?}"),
            g == [0.0; 3],
            "must be [0, 0, 0] for the five-bar (its closed form has no gravity term)",
        )?;
    }
    check(
        "robot.link1_m",
        robot.link1_m,
        robot.link1_m > 0.0 && robot.link1_m.is_finite(),
        "must be > 0",
    )?;
    check(
        "robot.link2_m",
        robot.link2_m,
        robot.link2_m > 0.0 && robot.link2_m.is_finite(),
        "must be > 0",
    )?;
    let line = surface.plane()?.planar()?;
    Ok(FiveBarKinematics {
        link1_m: robot.link1_m,
        link2_m: robot.link2_m,
        surface: line,
        elbow: robot.elbow,
    })
}

/// The dotted keys of one dynamics table, so that an error names the
/// section it came from (`plant.dynamics` or `controller.nominal`).
#[derive(Debug, Clone, Copy)]
pub struct DynamicsKeys {
    /// Key of `m11`.
    pub m11: &'static str,
    /// Key of `m22`.
    pub m22: &'static str,
    /// Key of `m12`.
    pub m12: &'static str,
    /// Key of `coriolis`.
    pub coriolis: &'static str,
}

/// Checks that the coefficients give a positive definite `M` (eq. 43 form).
pub fn validate_dynamics(d: &FiveBarDynamics, keys: &DynamicsKeys) -> Result<(), ConfigError> {
    check(
        keys.m11,
        d.m11,
        d.m11 > 0.0 && d.m11.is_finite(),
        "must be > 0",
    )?;
    check(
        keys.m22,
        d.m22,
        d.m22 > 0.0 && d.m22.is_finite(),
        "must be > 0",
    )?;
    let bound = (d.m11 * d.m22).sqrt();
    check(
        keys.m12,
        d.m12,
        d.m12.abs() < bound,
        &format!("must satisfy |m12| < sqrt(m11 m22) = {bound:.4} (M positive definite)"),
    )?;
    check(
        keys.coriolis,
        d.coriolis,
        d.coriolis.is_finite(),
        "must be finite",
    )
}

/// The dotted keys of one `[*.realtime]` table.
#[derive(Debug, Clone, Copy)]
pub struct RealtimeKeys {
    /// Key of `fifo_priority`.
    pub fifo_priority: &'static str,
    /// Key of `spin_margin_us`.
    pub spin_margin_us: &'static str,
}

/// Checks the ranges of a real-time section.
pub fn validate_realtime(r: &RealtimeConfig, keys: &RealtimeKeys) -> Result<(), ConfigError> {
    check(
        keys.fifo_priority,
        r.fifo_priority,
        r.fifo_priority <= 99,
        "must be in [0, 99]",
    )?;
    check(
        keys.spin_margin_us,
        r.spin_margin_us,
        r.spin_margin_us <= 500,
        "must be in [0, 500]",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_infinite_duration_has_no_cycle_count() {
        let run = RunConfig {
            duration_s: f64::INFINITY,
            ..RunConfig::default()
        };
        assert_eq!(run.cycle_count(), u64::MAX);
        assert_eq!(RunConfig::default().cycle_count(), 12_000);
        assert_eq!(RunConfig::default().period_ns(), 1_000_000);
    }

    #[test]
    fn dynamics_errors_name_their_own_section() {
        let keys = DynamicsKeys {
            m11: "x.m11",
            m22: "x.m22",
            m12: "x.m12",
            coriolis: "x.coriolis",
        };
        let d = FiveBarDynamics {
            m12: 5.0,
            ..FiveBarDynamics::PAPER
        };
        let err = validate_dynamics(&d, &keys).unwrap_err().to_string();
        assert!(err.contains("x.m12") && err.contains('5'), "{err}");
    }
}
