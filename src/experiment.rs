//! One experiment file, composed of both sides' sections: `[run]`,
//! `[robot]` and `[trajectory]` (nncomp-core), `[plant]` (nncomp-plant) and
//! `[controller]` (nncomp-controller). Each section validates itself; this
//! module checks the file as a whole (every key of every section) and
//! builds the objects `nncomp sim` runs. The daemons read the same file
//! through their own views (`nncomp_plant::cli::PlantFile`,
//! `nncomp_controller::cli::ControllerFile`), so all three see the same
//! numbers.

use std::path::Path;

use serde::{Deserialize, Serialize};

use nalgebra::Vector2;
use nncomp_controller::build::{self, FiveBarLaw};
use nncomp_controller::preflight::{self, PlantSide, Preflight};
use nncomp_controller::settings::ControllerConfig;
use nncomp_core::cli as files;
use nncomp_core::model::five_bar::FiveBarKinematics;
use nncomp_core::model::surface::SurfaceConfig;
use nncomp_core::settings::{check, robot_kinematics, RobotConfig, RobotModel, RunConfig};
use nncomp_core::task_space::TaskFrame;
use nncomp_core::trajectory::SineTrajectory;
use nncomp_plant::settings::PlantConfig;
use nncomp_plant::sim::{self, SimPlant};

pub use nncomp_core::cli::PRESETS;
pub use nncomp_core::settings::ConfigError;

/// The whole configuration of a run: one file feeds the simulator, the plant
/// process and the controller process.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Free text: what this configuration is for.
    pub description: String,
    /// Duration and sampling.
    pub run: RunConfig,
    /// Kinematics shared by plant and controller (exactly known).
    pub robot: RobotConfig,
    /// The surface pressed on, shared by plant and controller (exactly known).
    pub surface: SurfaceConfig,
    /// The plant side: runtime safety settings and the simulated robot.
    pub plant: PlantConfig,
    /// The control law and its NN.
    pub controller: ControllerConfig,
    /// Desired position and force.
    pub trajectory: SineTrajectory,
}

impl Config {
    /// The kinematics of `[robot]` against `[surface]` (validated at load).
    pub fn kinematics(&self) -> FiveBarKinematics {
        robot_kinematics(&self.robot, &self.surface).expect("validated at load")
    }

    /// The preset called `name`, validated.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        Self::layered(name, None)
    }

    /// Preset `name` with the file at `overlay` (if any) on top, validated.
    pub fn layered(name: &str, overlay: Option<&Path>) -> Result<Self, ConfigError> {
        let mut config: Self = files::load_layers(name, overlay)?;
        config.trajectory.load_waypoints()?;
        config.validate()?;
        Ok(config)
    }

    /// Preset `name` with the TOML text `overlay` on top (`origin` names it
    /// in errors), validated: one point of `nncomp sweep`.
    pub fn layered_text(name: &str, overlay: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut config: Self = files::load_layers_text(name, overlay, origin)?;
        config.trajectory.load_waypoints()?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration of one experiment run from the command line:
    /// preset `name` with `overlay` on top, then the command-line overrides
    /// (`--duration`, `--no-nn`), validated together with the error window
    /// start `window_from_s`. `nncomp sim` and `nncomp run` load through
    /// here; `nncomp-controller` through its own view with the same rules.
    pub fn experiment(
        name: &str,
        overlay: Option<&Path>,
        duration_s: Option<f64>,
        no_nn: bool,
        window_from_s: f64,
    ) -> Result<Self, ConfigError> {
        let mut config: Self = files::load_layers(name, overlay)?;
        config.trajectory.load_waypoints()?;
        if let Some(d) = duration_s {
            config.run.duration_s = d;
        }
        if no_nn {
            config.controller.nn.enabled = false;
        }
        config.validate()?;
        config.run.check_window(window_from_s)?;
        Ok(config)
    }

    /// Parses one complete TOML text (missing keys take their defaults) and
    /// validates it.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let mut config: Self = files::from_toml_text(text)?;
        config.trajectory.load_waypoints()?;
        config.validate()?;
        Ok(config)
    }

    /// Refuses a URDF arm (`[robot] model = "urdf"`) where only the
    /// five-bar runs so far: `for_what` completes "... so far, not ..." (`in a sweep`).
    pub fn require_five_bar(&self, for_what: &str) -> Result<(), ConfigError> {
        check(
            "robot.model",
            "\"urdf\"",
            self.robot.model == RobotModel::FiveBar,
            &format!(
                "runs in `nncomp sim` (without --mcap) and through the two processes \
                 (`nncomp run`, with --csv, --plot and --mcap) so far, not {for_what} \
                 (docs/ROBOTS.md)"
            ),
        )
    }

    /// Checks every section; the first violation is returned with its key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.run.validate()?;
        files::validate_log_level(&self.run)?;
        if self.robot.model == RobotModel::Urdf {
            return self.validate_urdf();
        }
        self.trajectory.require_line()?;
        let robot = robot_kinematics(&self.robot, &self.surface)?;
        self.plant.validate(&self.run, &robot)?;
        self.controller.validate(&self.run)?;
        self.trajectory.validate(self.run.sample_period_s)?;
        self.check_start_against_guard()?;
        self.preflight().map(drop)
    }

    /// What the pre-flight reads of `[plant]`: the start, the torque
    /// limit, whether the robot starts off the surface.
    pub fn plant_side(&self) -> PlantSide {
        PlantSide {
            initial_position_m: self.plant.initial_position_m,
            torque_limit_nm: self.plant.torque_limit_nm,
            off_surface: self.plant.initial_gap_m > 0.0,
        }
    }

    /// The pre-flight (`nncomp_controller::preflight`): `[trajectory]`
    /// walked over the run on the robot's kinematics and the nominal
    /// model, refused where it leaves the reachable surface, comes within
    /// the singularity guard's margin, starts too far from the robot or
    /// needs more torque than the plant accepts; torque warnings
    /// ([`Config::preflight_warnings`]). [`Config::validate`] runs it; a
    /// command line calls it again for the warnings. Set-up only.
    pub fn preflight(&self) -> Result<Preflight, ConfigError> {
        if self.robot.model == RobotModel::Urdf {
            return crate::arm_loop::preflight_urdf(self);
        }
        preflight::five_bar(
            &self.controller,
            &self.kinematics(),
            &self.run,
            &self.trajectory,
            &self.plant_side(),
        )
    }

    /// The pre-flight's torque warnings (the walk made again): the path's
    /// with `controller.torque_preflight = "warn"`, the first cycle's.
    pub fn preflight_warnings(&self) -> Vec<String> {
        self.preflight().map(|p| p.warnings).unwrap_or_default()
    }

    /// The sections a URDF arm reads, and what it does not model yet
    /// refused rather than ignored.
    fn validate_urdf(&self) -> Result<(), ConfigError> {
        self.plant.validate_for_arm(&self.run)?;
        let joints = crate::arm_loop::urdf_joint_names(&self.robot)?.len();
        self.controller.validate_for_joints(&self.run, joints)?;
        self.trajectory.validate(self.run.sample_period_s)?;
        crate::arm_loop::validate_urdf_config(self)?;
        self.preflight().map(drop)
    }

    /// The plant's start must not trip the controller's singularity guard
    /// at t = 0: both sides accept the file on their own, but the pair would
    /// fault in its first cycle (e.g. `plant.initial_position_m = 0.8466`,
    /// where `|det [J; P]|` is 0.0146 against the default guard 0.02).
    fn check_start_against_guard(&self) -> Result<(), ConfigError> {
        let q0 = sim::start_configuration(&self.plant.sim_params(), &self.kinematics())
            .expect("validated: the start is reachable");
        let frame = TaskFrame::<2, 1, 1>::new(&self.kinematics(), &q0, &Vector2::zeros());
        let det = frame.map_or(0.0, |f| f.det_jq.abs());
        let guard = self.controller.min_jacobian_det;
        check(
            "plant.initial_position_m",
            self.plant.initial_position_m,
            det >= guard,
            &format!(
                "starts at |det [J; P]| = {det:.4}, below controller.min_jacobian_det = {guard}: \
                 the controller would stop in its first cycle"
            ),
        )
    }

    /// The simulated plant of this experiment, at rest at its start.
    pub fn sim_plant(&self) -> SimPlant {
        sim::plant(&self.plant.sim_params(), &self.kinematics(), &self.run)
    }

    /// The control law of this experiment.
    pub fn control_law(&self) -> FiveBarLaw {
        build::control_law(&self.controller, &self.kinematics(), &self.run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_loads_and_validates() {
        for (name, _) in PRESETS {
            Config::preset(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn unknown_preset_names_the_choices() {
        let err = Config::preset("case9").unwrap_err().to_string();
        assert!(
            err.contains("case9") && err.contains("tuned-case1"),
            "{err}"
        );
    }

    #[test]
    fn unknown_key_is_named() {
        let err = Config::from_toml("[controller]\nk_dd = 2.0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("k_dd"), "{err}");
    }

    #[test]
    fn out_of_range_value_names_key_and_value() {
        let err = Config::from_toml("[controller]\nk_d = -3.5\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("controller.k_d") && err.contains("-3.5"),
            "{err}"
        );
        let err = Config::from_toml("[controller.nn]\nhidden = 0\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("controller.nn.hidden") && err.contains('0'),
            "{err}"
        );
        let err = Config::from_toml("[run]\nsample_period_s = -0.001\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.sample_period_s") && err.contains("-0.001"),
            "{err}"
        );
    }

    #[test]
    fn daemon_settings_are_range_checked_too() {
        for (text, key) in [
            ("[plant]\ntorque_limit_nm = 0.0\n", "plant.torque_limit_nm"),
            ("[plant]\nclock = \"sometimes\"\n", "sometimes"),
            (
                "[controller]\nlost_after_cycles = 0\n",
                "controller.lost_after_cycles",
            ),
            (
                "[controller.realtime]\nfifo_priority = 120\n",
                "controller.realtime.fifo_priority",
            ),
            (
                "[plant.realtime]\nspin_margin_us = 900\n",
                "plant.realtime.spin_margin_us",
            ),
            ("[controller]\nwarm_up_us = 800\n", "controller.warm_up_us"),
        ] {
            let err = Config::from_toml(text).unwrap_err().to_string();
            assert!(err.contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn wrong_type_shows_the_offending_line() {
        let err = Config::from_toml("[controller]\nlambda1 = \"thirty\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("lambda1") && err.contains("thirty"), "{err}");
    }

    #[test]
    fn a_partial_nominal_table_keeps_the_other_nominal_defaults() {
        let c = Config::from_toml("[controller.nominal]\nm11 = 2.0\n").expect("valid");
        assert_eq!(c.controller.nominal.m11, 2.0);
        assert_eq!(c.controller.nominal.m22, 0.5);
        assert_eq!(c.plant.dynamics.m22, 1.439);
    }

    #[test]
    fn a_user_file_is_layered_over_the_preset() {
        let dir = std::env::temp_dir().join(format!("nncomp-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("overlay.toml");
        std::fs::write(&path, "[plant.dynamics]\ncoriolis = 0.476\n").unwrap();
        let c = Config::layered("tuned-case2", Some(&path)).expect("valid");
        assert_eq!(c.plant.dynamics.coriolis, 0.476);
        assert_eq!(c.plant.dynamics.m11, 1.747);
        assert_eq!(c.controller.nominal.m12, 0.0, "Case 2 nominal kept");
        assert_eq!(c.controller.k_f, 100.0, "tuned gain kept");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_infinite_duration_runs_until_stopped_but_records_nothing() {
        let c = Config::from_toml("[run]\nduration_s = inf\n").expect("inf is valid");
        assert_eq!(c.run.cycle_count(), u64::MAX);
        let err = c
            .run
            .require_finite_duration("--csv")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.duration_s") && err.contains("inf"),
            "{err}"
        );
        assert!(err.contains("--csv"), "{err}");
        for text in ["[run]\nduration_s = nan\n", "[run]\nduration_s = 3601.0\n"] {
            let err = Config::from_toml(text).unwrap_err().to_string();
            assert!(err.contains("run.duration_s"), "{text}: {err}");
        }
        Config::default()
            .run
            .require_finite_duration("--csv")
            .expect("12 s is finite");
    }

    #[test]
    fn the_deploy_example_is_a_valid_overlay() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/example.toml");
        let c = Config::layered("tuned-case1", Some(&path)).expect("deploy/example.toml");
        assert_eq!(c.controller.warm_up_us, 50);
        assert_eq!(
            c.run.duration_s,
            f64::INFINITY,
            "a service runs until stopped"
        );
        assert_eq!(c.controller.realtime.fifo_priority, 80);
        assert_eq!(c.plant.realtime.cpu_affinity, vec![0]);
    }

    /// Regression: `plant.initial_position_m = 0.8466` passed validation,
    /// and the controller then stopped at t = 0 on its singularity guard.
    #[test]
    fn a_start_that_trips_the_singularity_guard_is_refused() {
        let err = Config::from_toml("[plant]\ninitial_position_m = 0.8466\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("plant.initial_position_m")
                && err.contains("0.8466")
                && err.contains("min_jacobian_det"),
            "{err}"
        );
        // A lower guard accepts the start; since the pre-flight (issue
        // 23), the default path, 0.50 m away from it, is refused on its
        // own account, and a path held at the start passes with a guard
        // whose 1.5x margin the start's |det| (0.0146) clears.
        let lower = "[plant]\ninitial_position_m = 0.8466\n[controller]\nmin_jacobian_det = 0.01\n";
        let err = Config::from_toml(lower).unwrap_err().to_string();
        assert!(
            err.contains("trajectory.offset_m") && err.contains("from the robot's start"),
            "{err}"
        );
        let held = "[plant]\ninitial_position_m = 0.8466\n[controller]\nmin_jacobian_det = 0.005\n\
                    [trajectory]\noffset_m = 0.8466\namplitude_m = 0.0\n";
        let ok = Config::from_toml(held);
        assert!(ok.is_ok(), "a lower guard accepts it: {ok:?}");
    }

    #[test]
    fn force_steps_out_of_time_order_are_refused() {
        let err = Config::from_toml(
            "[trajectory]\nforce_profile = \"steps\"\nforce_steps = [[2.0, 0.0], [1.0, 5.0]]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("trajectory.force_steps") && err.contains("time order"),
            "{err}"
        );
    }

    #[test]
    fn defaults_are_the_paper_values() {
        let c = Config::default();
        assert_eq!(c.plant.dynamics.coriolis, 0.467);
        assert_eq!((c.controller.lambda1, c.controller.lambda2), (30.0, 1.0));
        assert_eq!((c.controller.nn.gamma1, c.controller.nn.hidden), (0.04, 6));
        c.validate().expect("defaults are valid");
    }
}
