//! `[plant]`: the plant side's own section of an experiment file, and the
//! runtime settings derived from it.
//!
//! The section stays flat (one table with the runtime's keys and the
//! simulator's), so that every file written for earlier versions still
//! loads; `[plant.mock]` and `[plant.realtime]` are its sub-tables.

use serde::{Deserialize, Serialize};

use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::rt::process::RealtimeConfig;
use nncomp_core::settings::{
    check, validate_dynamics, validate_realtime, ConfigError, DynamicsKeys, RealtimeKeys, RunConfig,
};

use crate::mock::MockConfig;
use crate::sim::contact::{ContactConfig, ContactModel};
use crate::sim::sensors::SensorConfig;

/// Who owns the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clocking {
    /// One sample per command received.
    #[default]
    Follow,
    /// The plant's own clock at the sample period.
    FreeRun,
}

/// What the plant applies when it has no valid command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeTorque {
    /// Zero torque.
    Zero,
    /// Joint damping `tau = -D q'`.
    #[default]
    Damping,
}

impl SafeTorque {
    /// The safe torque of `N` joints for the joint velocities `dq` of the
    /// last reading, with damping `d` N m s/rad: 0, or `tau_i = -d q'_i`
    /// per joint. The runtime and the in-process sim both use it, so that a
    /// lockstep run equals the simulation. Real-time safe (on the stack).
    #[inline]
    pub fn torque<const N: usize>(self, d: f64, dq: [f64; N]) -> [f64; N] {
        match self {
            SafeTorque::Zero => [0.0; N],
            SafeTorque::Damping => dq.map(|v| -v * d),
        }
    }
}

/// What happens to a command over the torque limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverLimit {
    /// Refuse it and apply the safe torque.
    #[default]
    Reject,
    /// Clip each joint to the limit and flag `TORQUE_SATURATED`.
    Clip,
}

/// Which in-tree bridge `nncomp-plant` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeKind {
    /// The simulated five-bar on the wall ([`crate::sim::SimBridge`]).
    #[default]
    Sim,
    /// A mirror of the commanded torque with fault injection
    /// ([`crate::mock::MockBridge`], `[plant.mock]`).
    Mock,
}

/// The default RK4 steps per sample on the rigid wall, chosen from the
/// convergence test (docs/REPRODUCTION.md): at T = 1 ms one step is already
/// within 2.2e-13 rad of a step 256 times finer; two keep that margin for
/// sample periods up to a few ms, at a fifth of the cost of the 10 used
/// before.
pub const RIGID_SUBSTEPS: u32 = 2;

/// `[plant]`: the runtime's safety settings and the simulated robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Which bridge: `sim` (default) or `mock`.
    pub bridge: BridgeKind,
    /// RK4 steps per sample of the simulator on the rigid wall. Default
    /// [`RIGID_SUBSTEPS`]. Range [1, 1000]. (The compliant wall has its
    /// own, `plant.contact.substeps`.)
    pub substeps: u32,
    /// Initial position along the wall `r_p(0)` in m, at rest. Default 0.35.
    /// Must be reachable on the wall.
    pub initial_position_m: f64,
    /// Start this far off the wall, m, on the tool's side (along
    /// `[surface] normal`; only with a compliant wall). Default 0. Range
    /// [0, 0.1].
    pub initial_gap_m: f64,
    /// The wall model (`[plant.contact]`): rigid (default) or compliant.
    pub contact: ContactConfig,
    /// The simulated sensors (`[plant.sensors]`), all off by default.
    pub sensors: SensorConfig,
    /// True dynamics, eq. (43). Default the paper's robot with Coriolis
    /// coefficient 0.467; 0.476 is the printed eq. (44).
    pub dynamics: FiveBarDynamics,
    /// Who owns the clock in the plant daemon: `follow` (default) or `free-run`.
    pub clock: Clocking,
    /// Largest `|tau_i|` a command may ask for, N m. Default 50. Range > 0.
    pub torque_limit_nm: f64,
    /// A command over the limit is `reject`ed (default) or `clip`ped.
    pub over_limit: OverLimit,
    /// What the plant applies without a valid command: `damping` (default) or `zero`.
    pub safe_torque: SafeTorque,
    /// `D` of the damping safe torque `-D q'`, N m s/rad. Default 2. Range >= 0.
    pub safe_damping_nm_s: f64,
    /// Sample periods of wall time without an applied command before the
    /// watchdog expires (the hold stage, then the safe torque); 0 turns it
    /// off. Default 3. Range [0, 100000].
    pub watchdog_periods: u32,
    /// The hold stage: after the watchdog time without a command, the plant
    /// keeps the last applied torque for up to this many sample periods of
    /// wall time (flagged `TORQUE_HELD`, counted `held_cycles`) before the
    /// safe torque; 0 goes to the safe torque at once. Default
    /// [`HOLD_LAST_PERIODS`].
    /// Range [0, 1000].
    pub hold_last_periods: u32,
    /// The mock bridge's model and injected faults (`bridge = "mock"`).
    pub mock: MockConfig,
    /// Real-time set-up of the plant process.
    pub realtime: RealtimeConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            bridge: BridgeKind::Sim,
            substeps: RIGID_SUBSTEPS,
            initial_position_m: 0.35,
            initial_gap_m: 0.0,
            contact: ContactConfig::default(),
            sensors: SensorConfig::default(),
            dynamics: FiveBarDynamics::PAPER,
            clock: Clocking::Follow,
            torque_limit_nm: 50.0,
            over_limit: OverLimit::Reject,
            safe_torque: SafeTorque::Damping,
            safe_damping_nm_s: 2.0,
            watchdog_periods: 3,
            hold_last_periods: HOLD_LAST_PERIODS,
            mock: MockConfig::default(),
            realtime: RealtimeConfig::default(),
        }
    }
}

/// Default of `plant.hold_last_periods` (see docs/SAFETY.md for how it was
/// chosen and what it allows with a dead controller).
pub const HOLD_LAST_PERIODS: u32 = 20;

/// Keys of `[plant.dynamics]`.
pub const DYNAMICS_KEYS: DynamicsKeys = DynamicsKeys {
    m11: "plant.dynamics.m11",
    m22: "plant.dynamics.m22",
    m12: "plant.dynamics.m12",
    coriolis: "plant.dynamics.coriolis",
};

/// Keys of `[plant.realtime]`.
pub const REALTIME_KEYS: RealtimeKeys = RealtimeKeys {
    fifo_priority: "plant.realtime.fifo_priority",
    spin_margin_us: "plant.realtime.spin_margin_us",
};

impl PlantConfig {
    /// What a URDF arm's simulator takes of this section.
    pub fn arm_params(&self) -> crate::sim::arm::ArmPlantConfig {
        crate::sim::arm::ArmPlantConfig {
            substeps: self.substeps,
            initial_gap_m: self.initial_gap_m,
            contact: self.contact,
            sensors: self.sensors,
        }
    }

    /// What the simulator takes of this section.
    pub fn sim_params(&self) -> crate::sim::SimParams {
        crate::sim::SimParams {
            dynamics: self.dynamics,
            substeps: self.substeps,
            initial_position_m: self.initial_position_m,
            initial_gap_m: self.initial_gap_m,
            contact: self.contact,
            sensors: self.sensors,
        }
    }

    /// Checks `[plant.contact]`, `[plant.sensors]` and `initial_gap_m`:
    /// what every robot's simulated plant reads of the surface and the
    /// sensors.
    pub fn validate_surface_and_sensors(&self) -> Result<(), ConfigError> {
        self.contact.validate()?;
        self.sensors.validate()?;
        let rigid = self.contact.model == ContactModel::Rigid;
        check(
            "plant.initial_gap_m",
            self.initial_gap_m,
            (0.0..=0.1).contains(&self.initial_gap_m) && !(rigid && self.initial_gap_m != 0.0),
            if rigid {
                "must be 0 with the rigid wall (plant.contact.model = \"rigid\")"
            } else {
                "must be in [0, 0.1]"
            },
        )
    }

    /// Checks every range of `[plant]`, the start position against the
    /// robot's kinematics included.
    pub fn validate(&self, run: &RunConfig, robot: &FiveBarKinematics) -> Result<(), ConfigError> {
        self.validate_substeps()?;
        validate_dynamics(&self.dynamics, &DYNAMICS_KEYS)?;
        self.validate_surface_and_sensors()?;
        check(
            "plant.sensors.force_sensor",
            "\"six-axis\"",
            self.sensors.force_sensor == crate::sim::sensors::ForceSensor::Normal,
            "is for a URDF arm; the five-bar's sensor reads along the normal",
        )?;
        let reachable = crate::sim::start_configuration(&self.sim_params(), robot).is_some();
        check(
            "plant.initial_position_m",
            self.initial_position_m,
            reachable,
            "is not reachable on the wall (or singular)",
        )?;
        self.validate_runtime(run)
    }

    /// Checks what `[plant]` means for a URDF arm (`[robot] model =
    /// "urdf"`): the substeps, the surface and sensors, the runtime's keys;
    /// the five-bar's dynamics and start are not read, and only the
    /// simulator carries an arm (`bridge = "mock"` mirrors the five-bar).
    pub fn validate_for_arm(&self, run: &RunConfig) -> Result<(), ConfigError> {
        self.validate_substeps()?;
        self.validate_surface_and_sensors()?;
        check(
            "plant.bridge",
            "\"mock\"",
            self.bridge == BridgeKind::Sim,
            "mirrors the five-bar's two joints; a URDF arm runs on `bridge = \"sim\"`",
        )?;
        self.validate_runtime(run)
    }

    fn validate_substeps(&self) -> Result<(), ConfigError> {
        check(
            "plant.substeps",
            self.substeps,
            (1..=1000).contains(&self.substeps),
            "must be in [1, 1000]",
        )
    }

    /// The runtime's keys: limit, safe torque, watchdog, hold, the mock's,
    /// real time.
    fn validate_runtime(&self, run: &RunConfig) -> Result<(), ConfigError> {
        check(
            "plant.torque_limit_nm",
            self.torque_limit_nm,
            self.torque_limit_nm > 0.0 && self.torque_limit_nm.is_finite(),
            "must be > 0",
        )?;
        check(
            "plant.safe_damping_nm_s",
            self.safe_damping_nm_s,
            self.safe_damping_nm_s >= 0.0 && self.safe_damping_nm_s.is_finite(),
            "must be >= 0",
        )?;
        check(
            "plant.watchdog_periods",
            self.watchdog_periods,
            self.watchdog_periods <= 100_000,
            "must be in [0, 100000]",
        )?;
        check(
            "plant.hold_last_periods",
            self.hold_last_periods,
            self.hold_last_periods <= 1000,
            "must be in [0, 1000]",
        )?;
        self.mock.validate(run)?;
        validate_realtime(&self.realtime, &REALTIME_KEYS)
    }

    /// The runtime's settings for a run with sample period `run`.
    pub fn runtime_settings(&self, run: &RunConfig) -> RuntimeSettings {
        RuntimeSettings {
            clocking: self.clock,
            period_ns: run.period_ns(),
            torque_limit_nm: self.torque_limit_nm,
            over_limit: self.over_limit,
            safe_torque: self.safe_torque,
            safe_damping_nm_s: self.safe_damping_nm_s,
            watchdog_periods: self.watchdog_periods,
            hold_last_periods: self.hold_last_periods,
        }
    }
}

/// What the runtime needs to know, whatever the bridge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuntimeSettings {
    /// Who owns the clock.
    pub clocking: Clocking,
    /// Sample period in ns.
    pub period_ns: u64,
    /// `|tau_i|` allowed, N m.
    pub torque_limit_nm: f64,
    /// Reject or clip.
    pub over_limit: OverLimit,
    /// Safe torque kind.
    pub safe_torque: SafeTorque,
    /// `D` of the damping safe torque, N m s/rad.
    pub safe_damping_nm_s: f64,
    /// Sample periods without a command before the watchdog trips (0: off).
    pub watchdog_periods: u32,
    /// Samples of the hold stage before the trip (0: none).
    pub hold_last_periods: u32,
}

impl Default for RuntimeSettings {
    /// The contract's defaults at a 1 ms period.
    fn default() -> Self {
        PlantConfig::default().runtime_settings(&RunConfig::default())
    }
}
