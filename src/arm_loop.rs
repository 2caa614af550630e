//! A serial arm from its URDF pressing on a plane, in one process: the
//! paper's law (eqs. 24-41) for `N` joints behind `[robot] model =
//! "urdf"` in `nncomp sim` (docs/ROBOTS.md).
//!
//! The loop joins the two values the daemons run, without the transport:
//! the plant's [`ArmSim`] (the URDF's chain, CRBA and RNEA, on the rigid
//! plane by the five-bar's constrained RK4 with projection, eqs. 1-6, or
//! on a compliant plane, read by the five-bar's sensor models) and the
//! controller's [`ArmCycle`] (the law with exact kinematics,
//! `Phi = n . (p - point)`, and the nominal chain with every link's mass
//! and inertia scaled by `[controller] nominal_inertia_scale`, 0.7 in the presets: 30%
//! light, the way the paper's Case 1 errs). The plant's reading goes to
//! the controller as the joint state its runtime would publish, and the
//! controller's tracker summarises the run, so a lockstep run through the
//! two processes gives the same numbers to the last bit. The desired
//! motion (`nncomp_core::plane_motion::PlaneMotion`) runs the first free
//! coordinates as the paper's sine, a circle or waypoints about the home's,
//! holds the others (the orientation), and presses with the force profile
//! of `[trajectory]`.

use nalgebra::SVector;

use nncomp_controller::build;
use nncomp_controller::control_law::{ControlOutput, Measurement};
use nncomp_controller::cycle_law::ArmCycle;
use nncomp_controller::phases::Phase;
use nncomp_controller::preflight::Preflight;
use nncomp_controller::settings::ControllerConfig;
use nncomp_controller::tracking::{Record, Run, Summary, Tracker};
use nncomp_core::arm_setup::{check_arm, with_arm, ArmVisitor};
use nncomp_core::model::chain::ChainDescription;
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::plane_motion::DesiredMotion;
use nncomp_core::settings::{ConfigError, RunConfig};
use nncomp_core::trajectory::{Desired, PathShape, SineTrajectory};
use nncomp_plant::settings::SafeTorque;
use nncomp_plant::sim::arm::ArmSim;

pub use nncomp_plant::sim::arm::{ArmPlant, ArmPlantConfig, ArmWall, CompliantArm};

use crate::experiment::Config;
use crate::sim::SimError;

/// Why an arm loop could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum ArmSetupError {
    /// The chain and the surface do not make a square `[J; P]`, or the
    /// start is not reachable.
    #[error("{0}")]
    Arm(#[from] nncomp_core::model::constrained_arm::ConstrainedArmError),
    /// The chain could not be built.
    #[error("{0}")]
    Chain(#[from] nncomp_core::model::chain::ChainError),
}

/// One sample of the loop.
#[derive(Debug, Clone, Copy)]
pub struct ArmStep<const N: usize, const P: usize> {
    /// What was measured.
    pub meas: Measurement<N, 1>,
    /// What was desired.
    pub desired: Desired<P, 1>,
    /// What the law computed.
    pub out: ControlOutput<N, 1, P>,
}

/// The errors of a run over its window, RMS: what `nncomp sim` prints for
/// a URDF arm (the controller daemon's summary has the same keys among its
/// own).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ArmSummary {
    /// Samples run.
    pub cycles: u64,
    /// The position error along the path (the first free coordinate, and
    /// the second for a circle), m.
    pub position_error_rms_m: f64,
    /// Every free coordinate's error, as one norm (m and rad mixed).
    pub task_error_rms: f64,
    /// `lambda - lambda_d`, N.
    pub force_error_rms_n: f64,
    /// The smallest contact force in the window, N (> 0: pressing
    /// throughout).
    pub force_min_n: f64,
    /// The largest `|tau_i|` commanded over the whole run, N m.
    pub torque_max_nm: f64,
    /// Contacts made over the run (1 when the contact phases are off: the
    /// law starts on the surface).
    pub contacts_made: u32,
    /// Contacts lost over the run.
    pub contacts_lost: u32,
}

impl ArmSummary {
    /// The arm's numbers of a tracker's summary (one built with
    /// [`Tracker::for_arm`]).
    pub fn of(s: &Summary) -> Self {
        let arm = s.arm.expect("an arm's tracker");
        Self {
            cycles: s.cycles,
            position_error_rms_m: s.position_error_rms_m,
            task_error_rms: arm.task_error_rms,
            force_error_rms_n: s.force_error_rms_n,
            force_min_n: arm.force_min_n,
            torque_max_nm: arm.torque_max_nm,
            contacts_made: s.contacts_made,
            contacts_lost: s.contacts_lost,
        }
    }
}

/// A URDF arm on a plane under the law, in one process: the plant's
/// [`ArmSim`] and the controller's [`ArmCycle`], the same values the two
/// daemons run, joined by the joint state the plant's runtime would
/// publish.
#[derive(Debug, Clone)]
pub struct ArmLoop<const N: usize, const P: usize> {
    /// The true robot against the plane, and its sensors.
    pub plant: ArmSim<N, P>,
    /// The controller: the law and its desired motion.
    pub controller: ArmCycle<N, P>,
    /// The sample period, s.
    sample_period_s: f64,
    /// The plant's safe torque, applied while the contact is released (a
    /// disabled command), and its damping, N m s/rad.
    safe_torque: (SafeTorque, f64),
}

impl<const N: usize, const P: usize> ArmLoop<N, P> {
    /// `arm` (its true chain), started at rest at its home (moved
    /// `plant.initial_gap_m` off the plane, and projected on the plane when
    /// it is rigid), under the law of `controller` with the nominal model
    /// `nominal` (the chain with inertias scaled, say), sampled as `run`
    /// says, against the plane and with the sensors of `plant`, along
    /// `trajectory` (its path: the sine, the circle or the waypoints) about
    /// the home's free coordinates. Set-up only.
    pub fn new(
        arm: ConstrainedArm<N, P>,
        nominal: &ChainDescription,
        controller: &ControllerConfig,
        run: &RunConfig,
        plant: &ArmPlantConfig,
        trajectory: &SineTrajectory,
    ) -> Result<Self, ArmSetupError> {
        let period = run.sample_period_s;
        Ok(Self {
            plant: ArmSim::new(arm, plant, period)?,
            controller: build::arm_cycle(controller, nominal, arm, run, trajectory)?,
            sample_period_s: period,
            safe_torque: {
                let p = nncomp_plant::settings::PlantConfig::default();
                (p.safe_torque, p.safe_damping_nm_s)
            },
        })
    }

    /// The plant's safe torque `kind` with `damping_nm_s` (`[plant]
    /// safe_torque`, `safe_damping_nm_s`), applied while released.
    pub fn with_safe_torque(mut self, kind: SafeTorque, damping_nm_s: f64) -> Self {
        self.safe_torque = (kind, damping_nm_s);
        self
    }

    /// One sample: read the plant's sensors at `t_k`, hand the reading on
    /// as the joint state, run the law, integrate one sample under the
    /// torque held (the plant's safe torque once released, with its holding
    /// torque against gravity, as the runtime applies a disabled command).
    /// Allocation-free.
    pub fn step(&mut self) -> Result<ArmStep<N, P>, SimError> {
        let m = self.plant.measure();
        let state = m.joint_state(m.flags(), 0, 0, 0);
        let meas = self.controller.measurement(&state);
        let desired = self.controller.motion.at(meas.t_s);
        let out = self.controller.update(&meas, &desired)?;
        if out.phase == Phase::Released {
            let (kind, damping) = self.safe_torque;
            let tau =
                SVector::<f64, N>::from(kind.torque(damping, m.dq_rad_s)) + self.plant.holding();
            self.plant.step(&tau)?;
        } else {
            self.plant.step(&out.u)?;
        }
        Ok(ArmStep { meas, desired, out })
    }

    /// Runs `run.duration_s` and summarises the errors over
    /// `[window_from_s, duration_s]` with the controller's tracker, the
    /// daemon's code; with `record`, every sample is kept.
    pub fn run_tracked(
        &mut self,
        preset: &str,
        run: &RunConfig,
        window_from_s: f64,
        record: bool,
    ) -> Result<Run, SimError> {
        use nncomp_controller::cycle_law::CycleLaw;
        let cycles = run.cycle_count();
        let mut tracker: Tracker =
            self.controller
                .tracker(window_from_s, self.sample_period_s, cycles, record);
        for _ in 0..cycles {
            let step = self.step()?;
            tracker.add(step.meas.t_s, &step.desired, step.meas.lambda[0], &step.out);
        }
        self.controller.check_contact_made()?;
        Ok(tracker.finish(preset, run, cycles, &self.controller.tally()))
    }

    /// Runs `duration_s` and summarises the errors over
    /// `[window_from_s, duration_s]`.
    pub fn run(&mut self, duration_s: f64, window_from_s: f64) -> Result<ArmSummary, SimError> {
        let run = RunConfig {
            duration_s,
            sample_period_s: self.sample_period_s,
            ..RunConfig::default()
        };
        self.run_tracked("", &run, window_from_s, false)
            .map(|r| ArmSummary::of(&r.summary))
    }
}

/// Where PyPI's `example-robot-data` keeps the UR5's URDF, under
/// site-packages.
const UR5_RELATIVE_PATH: &str =
    "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf";

/// The UR5 URDF of PyPI's `example-robot-data` (installed as the README
/// says), or `None` when the package is not installed; `NNCOMP_UR5_URDF`
/// names another file. For tests and benchmarks.
pub fn ur5_urdf() -> Option<std::path::PathBuf> {
    if let Some(path) = std::env::var_os("NNCOMP_UR5_URDF") {
        return Some(path.into());
    }
    let script = format!(
        "import site, sysconfig, os\n\
         roots = set(site.getsitepackages()) | {{sysconfig.get_paths()['purelib']}}\n\
         hits = [os.path.join(r, '{UR5_RELATIVE_PATH}') for r in sorted(roots)]\n\
         print(next((h for h in hits if os.path.isfile(h)), ''))"
    );
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(script)
        .output()
        .ok()?;
    let path = String::from_utf8_lossy(&out.stdout).trim().to_owned();
    (!path.is_empty()).then(|| path.into())
}

/// The built-in UR5 (`presets/robots/ur5.urdf`, to `tool0`) pressing
/// `force_n` on a horizontal table through its tool point at the home pose
/// `[0.4, -1.2, 1.6, -1.9, -1.5, 0.3]` rad, its tool on `path` of
/// `amplitude_m` in the table's plane at 0.25 Hz with the tool's
/// orientation held; the nominal model 30% light; the law of `controller`.
/// For tests and benchmarks of a 6-joint cycle.
pub fn ur5_on_a_table(
    controller: &ControllerConfig,
    run: &RunConfig,
    path: PathShape,
    amplitude_m: f64,
    force_n: f64,
) -> Result<ArmLoop<6, 5>, String> {
    use nncomp_core::model::surface::Plane;
    use nncomp_core::model::urdf::{UrdfModel, UrdfOptions};
    let text = nncomp_core::cli::builtin_robot("ur5").expect("the UR5 is built in");
    let model = UrdfModel::parse(text, &UrdfOptions::new("tool0")).map_err(|e| e.to_string())?;
    let d = model.description;
    let home = SVector::<f64, 6>::from([0.4, -1.2, 1.6, -1.9, -1.5, 0.3]);
    let probe = nncomp_core::model::chain::SerialChain::<6>::new(&d).map_err(|e| e.to_string())?;
    let plane = Plane {
        point: probe.tool_placement(&home).translation,
        normal: nalgebra::Vector3::z(),
    };
    let arm = ConstrainedArm::<6, 5>::spatial(&d, plane, home).map_err(|e| e.to_string())?;
    let trajectory = SineTrajectory {
        path,
        amplitude_m,
        frequency_hz: 0.25,
        force_n,
        ..SineTrajectory::default()
    };
    ArmLoop::new(
        arm,
        &d.with_inertia_scaled(0.7),
        controller,
        run,
        &ArmPlantConfig::rigid(2),
        &trajectory,
    )
    .map_err(|e| e.to_string())
}

/// What `nncomp sim` prints for a URDF arm (`--json`: one object).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ArmRun {
    /// The preset or file it came from.
    pub preset: String,
    /// Always "urdf".
    pub robot: &'static str,
    /// The movable joints, base to tool.
    pub joints: Vec<String>,
    /// Whether the NN ran.
    pub nn: bool,
    /// The run's length, s.
    pub duration_s: f64,
    /// Where the error window starts, s.
    pub window_from_s: f64,
    /// The errors.
    #[serde(flatten)]
    pub summary: ArmSummary,
}

/// The movable joints of `[robot]`'s URDF chain, base to tool; errors name
/// the key. Set-up only.
pub fn urdf_joint_names(
    robot: &nncomp_core::settings::RobotConfig,
) -> Result<Vec<String>, ConfigError> {
    nncomp_core::arm_setup::urdf_chain(robot).map(|(_, names)| names)
}

/// Builds the loop of a configuration and runs it (or only builds it).
struct RunArm<'a> {
    config: &'a Config,
    preset: &'a str,
    window_from_s: f64,
    run: bool,
    record: bool,
}

impl ArmVisitor for RunArm<'_> {
    type Output = Result<Option<Run>, String>;
    fn visit<const N: usize, const P: usize>(
        self,
        arm: ConstrainedArm<N, P>,
        description: &ChainDescription,
    ) -> Self::Output {
        let c = self.config;
        let mut lp = ArmLoop::new(
            arm,
            &c.controller
                .nominal_chain(description)
                .map_err(|e| e.to_string())?,
            &c.controller,
            &c.run,
            &c.plant.arm_params(),
            &c.trajectory,
        )
        .map_err(|e| e.to_string())?
        .with_safe_torque(c.plant.safe_torque, c.plant.safe_damping_nm_s);
        if !self.run {
            return Ok(None);
        }
        lp.run_tracked(self.preset, &c.run, self.window_from_s, self.record)
            .map(Some)
            .map_err(|e| e.to_string())
    }
}

/// Checks a `[robot] model = "urdf"` configuration at load: the URDF, the
/// joint count against the surface, the path, and the start with the
/// plant's gap; errors name the key.
pub fn validate_urdf_config(config: &Config) -> Result<(), ConfigError> {
    check_arm(&config.robot, &config.surface, &config.trajectory)?;
    let (built, _) = with_arm(
        &config.robot,
        &config.surface,
        RunArm {
            config,
            preset: "",
            window_from_s: 0.0,
            run: false,
            record: false,
        },
    )?;
    built.map(|_| ()).map_err(|e| ConfigError::OutOfRange {
        key: "robot.home_q_rad",
        value: format!("{:?}", config.robot.home_q_rad),
        expected: format!("gives no start: {e}"),
    })
}

/// The pre-flight of a `[robot] model = "urdf"` configuration
/// (`nncomp_controller::cli::preflight_urdf`, the controller daemon's).
pub fn preflight_urdf(config: &Config) -> Result<Preflight, ConfigError> {
    nncomp_controller::cli::preflight_urdf(
        &config.robot,
        &config.surface,
        &config.controller,
        &config.run,
        &config.trajectory,
        &config.plant_side(),
    )
}

/// `nncomp sim` for a `[robot] model = "urdf"` configuration: the arm in
/// one process for `run.duration_s`, errors over `[window_from_s, end]`.
pub fn simulate_urdf(config: &Config, preset: &str, window_from_s: f64) -> Result<ArmRun, String> {
    simulate_urdf_recorded(config, preset, window_from_s, false).map(|(run, _)| run)
}

/// [`simulate_urdf`], with every sample's record when `record` (the
/// vector is allocated once, before the loop).
pub fn simulate_urdf_recorded(
    config: &Config,
    preset: &str,
    window_from_s: f64,
    record: bool,
) -> Result<(ArmRun, Vec<Record>), String> {
    let (run, joints) = with_arm(
        &config.robot,
        &config.surface,
        RunArm {
            config,
            preset,
            window_from_s,
            run: true,
            record,
        },
    )
    .map_err(|e| e.to_string())?;
    let run = run?.expect("a run");
    let arm_run = ArmRun {
        preset: preset.to_owned(),
        robot: "urdf",
        joints,
        nn: config.controller.nn.enabled,
        duration_s: config.run.duration_s,
        window_from_s,
        summary: ArmSummary::of(&run.summary),
    };
    Ok((arm_run, run.records))
}
