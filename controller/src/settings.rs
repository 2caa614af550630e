//! `[controller]`: the controller side's own section of an experiment
//! file (gains of eqs. 26-28, the nominal model, the NN of eqs. 32 and
//! 38-41, the loop's supervision and real-time settings), its validation,
//! and the enums the loop is configured with.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use nncomp_core::model::five_bar::FiveBarDynamics;
use nncomp_core::rt::process::RealtimeConfig;
use nncomp_core::settings::{
    check, validate_dynamics, validate_realtime, ConfigError, DynamicsKeys, RealtimeKeys, RunConfig,
};

use crate::compensator::{Activation, WeightInit, MAX_HIDDEN, MAX_INPUTS};
use crate::control_law::{ForceFeedthrough, NnInput, NnWiring, MAX_TAPS};
use crate::nominal_arm::{nominal_chain, LinkInertia};
use crate::phases::{OnContactLoss, PhaseSettings};
use crate::plausibility::{PenetrationLimit, Plausibility};
use crate::preflight::TorquePreflight;

/// What the controller does when the plant is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnPlantLost {
    /// Command the safe torque and exit with status 1.
    #[default]
    Exit,
    /// Command the safe torque and wait for the plant (or a new one) to
    /// publish again, then start the law afresh.
    Wait,
}

/// What survives a plant's return, with [`OnPlantLost::Wait`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnPlantReturn {
    /// Integrators and the NN start again from their initial values.
    #[default]
    Reset,
    /// Integrators restart; the NN keeps its learned weights.
    KeepWeights,
}

/// How the controller is clocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Wait for each answer; no timer.
    Lockstep,
    /// Absolute deadlines at the sample period.
    #[default]
    Realtime,
}

/// `[controller]`: gains of eqs. (26)-(28) and the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// A URDF arm's nominal model (`[robot] model = "urdf"`): the URDF's
    /// chain with every link's mass and rotational inertia times this (0.7:
    /// 30% light, the way the paper's Case 1 errs). Default 1. Range
    /// (0, 10]. The five-bar's nominal model is `[controller.nominal]`.
    pub nominal_inertia_scale: f64,
    /// `Lambda1` in 1/s. Default 30 (paper). Range > 0.
    pub lambda1: f64,
    /// `Lambda2` in m/(N s^2). Default 1 (paper). Range >= 0.
    pub lambda2: f64,
    /// `K_D` of the damping term. Default 1 (the paper's implicit gain). Range > 0.
    pub k_d: f64,
    /// `K_F` of `r2 = lambda_d - K_F e_f` in 1/s. Default 0 (plain reading).
    /// Range [0, 1/T): above `1/T` the integral force loop is unstable.
    pub k_f: f64,
    /// Damping along the wall normal `K_N`, N s/m: the term `-J^T K_N r_f'`,
    /// not in the paper, for a compliant wall (docs/REALISM.md). Default 0
    /// (off, the paper's law). Range >= 0.
    pub k_n: f64,
    /// Damping along the wall normal from the force's rate, `K_FD` in s:
    /// the term `+J^T K_FD lambda_f'`, not in the paper; on a wall of
    /// stiffness `k` it damps like `k_n = K_FD k` (docs/REALISM.md).
    /// Default 0 (off). Range [0, 0.1].
    pub k_fd: f64,
    /// `measured` (the paper, default): the force error feeds `r_pr''`;
    /// `none`: it is left out of it (docs/ROBUSTNESS.md).
    pub force_feedthrough: ForceFeedthrough,
    /// Nominal dynamics `M^`, `C^`, `g^`. Default Case 1, eqs. (49)-(51).
    pub nominal: FiveBarDynamics,
    /// A URDF arm's nominal bodies in place of the URDF's (times
    /// `nominal_inertia_scale`), by the joint that moves each
    /// (`[controller.nominal_links.<joint>]`: `mass_kg`, `com_m`,
    /// `inertia_kg_m2`; `crate::nominal_arm`, what `nncomp identify`
    /// writes). Default none.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub nominal_links: BTreeMap<String, LinkInertia>,
    /// The NN compensator.
    pub nn: NnConfig,
    /// Real-time mode: stale cycles in a row after which the plant is lost.
    /// Default 50. Range [1, 100000].
    pub lost_after_cycles: u32,
    /// Lockstep mode: how long to wait for the plant's answer before it is
    /// lost, s. Default 2. Range (0, 600].
    pub lockstep_timeout_s: f64,
    /// Wall time between two statistics log events, s. Default 1. Range (0, 3600].
    pub log_interval_s: f64,
    /// Deadline budget (wake-up lateness + execution) in us; 0 means one
    /// sample period. Default 0.
    pub budget_us: u32,
    /// Cache warm-up, us before each deadline; 0 = off. The controller wakes
    /// this long before the deadline, runs the law once on the last state in
    /// a scratch copy and touches the transport's ports, then waits for the
    /// deadline (sleeping, or spinning its last `realtime.spin_margin_us`),
    /// so that the cycle itself finds code and data in the caches
    /// (docs/PERFORMANCE.md measures it: execution p99 about halved on the
    /// project's VMs). Default 50. Range [0, 500].
    pub warm_up_us: u32,
    /// When the plant is lost: `exit` (status 1, default) or `wait` for it.
    pub on_plant_lost: OnPlantLost,
    /// When a lost plant returns: `reset` the integrators and the NN
    /// (default) or `keep-weights` of the NN.
    pub on_plant_return: OnPlantReturn,
    /// The controller stops (safe torque, exit 1) when `|e_p|` exceeds this,
    /// m. Default 0.5 (the literal presets stay below 0.33 in 12 s). Range > 0.
    pub max_position_error_m: f64,
    /// ... or when `|det [J; P]|` falls below this (near a singularity),
    /// m^2. Default 0.02 (the paper's workspace stays above 0.2). Range >= 0.
    pub min_jacobian_det: f64,
    /// What the pre-flight does when the torque it estimates along the
    /// path (the nominal model's, and the law's first cycle from rest)
    /// exceeds `plant.torque_limit_nm`: `refuse` the configuration
    /// (default) or `warn` and run (`crate::preflight`, docs/SAFETY.md).
    pub torque_preflight: TorquePreflight,
    /// A state whose position is off the wall by more than this is not
    /// used, m (`|Phi(q)|`). Default 0.001; 0 turns the check off (a bridge
    /// without a wall, such as the mock). Range [0, 1].
    pub max_constraint_error_m: f64,
    /// Deepest a state may be into a wall that is entered (a compliant or
    /// a third-party wall), m; 0 (default): derived from `[plant.contact]`
    /// when it is compliant (`crate::plausibility::PenetrationLimit::derived`),
    /// else `max_constraint_error_m` on both sides (the rigid wall). Set it
    /// for a plant whose wall `[plant.contact]` does not describe (the
    /// MuJoCo bridge's contact, docs/REALISM.md). Range [0, 1].
    pub max_penetration_m: f64,
    /// A state with a joint faster than this is not used, rad/s. Default 20
    /// (the paper's motion stays below 2); 0 turns the check off. Range >= 0.
    pub max_joint_velocity_rad_s: f64,
    /// Implausible states in a row after which the controller stops (safe
    /// torque, exit 1). Default 50. Range [1, 100000].
    pub implausible_states_to_fault: u32,
    /// The plant's torque limit as the controller knows it, N m per joint
    /// (the plant's `plant.torque_limit_nm`; a bridge's own, which `nncomp
    /// conform --torque-limit` checks): the law keeps every command within
    /// it, clipping with anti-windup (no force integration, no NN learning
    /// on a clipped sample). Default 50 (the contract's default limit).
    /// Range > 0.
    pub torque_limit_nm: f64,
    /// Commands in a row the plant refused (`COMMAND_REJECTED`) after
    /// which the controller stops (safe torque, exit 1), naming the
    /// refusals. Default 20 (20 ms at 1 kHz). Range [1, 100000].
    pub refusals_to_fault: u32,
    /// Largest change of each joint's torque, N m/s (libfranka's limit is
    /// 1000); 0 = off (default). Range >= 0.
    pub torque_rate_limit_nm_per_s: f64,
    /// Low-pass filters of the measurements (`[controller.filters]`).
    pub filters: FilterConfig,
    /// Contact phases (`[controller.contact]`).
    pub contact: ContactConfig,
    /// Real-time set-up of the controller process.
    pub realtime: RealtimeConfig,
}

/// `[controller.filters]`: first-order low-passes of the measurements
/// before the law (libfranka's gain, `crate::filters`); 0 = off.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// Cutoff of the contact-force low-pass, Hz (libfranka's default is
    /// 100); 0 = off (default). Range [0, 1/(2T)).
    pub force_cutoff_hz: f64,
    /// Cutoff of the joint-velocity low-pass, Hz; 0 = off (default).
    /// Range [0, 1/(2T)).
    pub velocity_cutoff_hz: f64,
    /// Cutoff of a second low-pass of the normal velocity `J q'`, for the
    /// normal damping `k_n` only, Hz; 0 = off (default). Range [0, 1/(2T)).
    pub normal_velocity_cutoff_hz: f64,
}

/// `[controller.contact]`: approach, bumpless transfer and loss of contact
/// (`crate::phases`). Off by default: the paper's law from the first sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Run the phases. Default false.
    pub phases: bool,
    /// Approach speed against the surface's normal (into the surface), m/s
    /// (`crate::phases`). Default 0.01. Range (0, 0.5].
    pub approach_speed_m_s: f64,
    /// Filtered contact force `lambda` that ends the approach, N (positive
    /// when pressing, docs/CONTRACT.md "Units, clocks and signs"); also the
    /// smallest `lambda_d` that counts as a contact force commanded.
    /// Default 1. Range > 0.
    pub contact_force_n: f64,
    /// Bumpless transfer time, s (0 = none). Default 0.1. Range [0, 10].
    pub transfer_s: f64,
    /// Contact is lost when the filtered pressing force stays below this,
    /// N ... Default 0.5. Range [0, contact_force_n).
    pub loss_force_n: f64,
    /// ... for this long, s. Default 0.02. Range (0, 10].
    pub loss_time_s: f64,
    /// After a lost contact: `approach` again (default) or `safe` torque
    /// to the end of the run.
    pub on_loss: OnContactLoss,
    /// An approach whose set-point travels this far without contact stops
    /// the controller (no wall where one was expected), m. Default 0.05.
    /// Range (0, 1]. (A run that ends without ever making contact fails
    /// too, at its end.)
    pub max_travel_m: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            phases: false,
            approach_speed_m_s: 0.01,
            contact_force_n: 1.0,
            transfer_s: 0.1,
            loss_force_n: 0.5,
            loss_time_s: 0.02,
            on_loss: OnContactLoss::Approach,
            max_travel_m: 0.05,
        }
    }
}

impl ContactConfig {
    /// The phases' settings at sample period `period_s`, or `None` when off.
    pub fn settings(&self, period_s: f64) -> Option<PhaseSettings> {
        let samples = |s: f64| (s / period_s).round() as u32;
        self.phases.then(|| PhaseSettings {
            approach_speed_m_s: self.approach_speed_m_s,
            contact_force_n: self.contact_force_n,
            transfer_samples: samples(self.transfer_s),
            loss_force_n: self.loss_force_n,
            loss_samples: samples(self.loss_time_s).max(1),
            on_loss: self.on_loss,
            max_travel_m: self.max_travel_m,
        })
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let c = self;
        check(
            "controller.contact.approach_speed_m_s",
            c.approach_speed_m_s,
            c.approach_speed_m_s > 0.0 && c.approach_speed_m_s <= 0.5,
            "must be in (0, 0.5]",
        )?;
        check(
            "controller.contact.contact_force_n",
            c.contact_force_n,
            c.contact_force_n > 0.0 && c.contact_force_n.is_finite(),
            "must be > 0",
        )?;
        check(
            "controller.contact.transfer_s",
            c.transfer_s,
            (0.0..=10.0).contains(&c.transfer_s),
            "must be in [0, 10]",
        )?;
        check(
            "controller.contact.loss_force_n",
            c.loss_force_n,
            c.loss_force_n >= 0.0 && c.loss_force_n < c.contact_force_n,
            &format!(
                "must be in [0, controller.contact.contact_force_n = {})",
                c.contact_force_n
            ),
        )?;
        check(
            "controller.contact.loss_time_s",
            c.loss_time_s,
            c.loss_time_s > 0.0 && c.loss_time_s <= 10.0,
            "must be in (0, 10]",
        )?;
        check(
            "controller.contact.max_travel_m",
            c.max_travel_m,
            c.max_travel_m > 0.0 && c.max_travel_m <= 1.0,
            "must be in (0, 1]",
        )
    }
}

impl ControllerConfig {
    /// A URDF arm's nominal chain (`crate::nominal_arm`): `description`
    /// times `nominal_inertia_scale`, the bodies of `nominal_links` in
    /// place. Set-up only.
    pub fn nominal_chain(
        &self,
        description: &nncomp_core::model::chain::ChainDescription,
    ) -> Result<nncomp_core::model::chain::ChainDescription, ConfigError> {
        nominal_chain(description, self.nominal_inertia_scale, &self.nominal_links)
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            nominal_inertia_scale: 1.0,
            lambda1: 30.0,
            lambda2: 1.0,
            k_d: 1.0,
            k_f: 0.0,
            k_n: 0.0,
            k_fd: 0.0,
            force_feedthrough: ForceFeedthrough::Measured,
            nominal: FiveBarDynamics::NOMINAL_CASE1,
            nominal_links: BTreeMap::new(),
            nn: NnConfig::default(),
            lost_after_cycles: 50,
            lockstep_timeout_s: 2.0,
            log_interval_s: 1.0,
            budget_us: 0,
            warm_up_us: 50,
            on_plant_lost: OnPlantLost::Exit,
            on_plant_return: OnPlantReturn::Reset,
            max_position_error_m: 0.5,
            min_jacobian_det: 0.02,
            torque_preflight: TorquePreflight::Refuse,
            max_constraint_error_m: 0.001,
            max_penetration_m: 0.0,
            max_joint_velocity_rad_s: 20.0,
            implausible_states_to_fault: 50,
            torque_limit_nm: 50.0,
            refusals_to_fault: 20,
            torque_rate_limit_nm_per_s: 0.0,
            filters: FilterConfig::default(),
            contact: ContactConfig::default(),
            realtime: RealtimeConfig::default(),
        }
    }
}

/// `[controller.nn]`: the compensator of eqs. (32), (38)-(41).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NnConfig {
    /// Run with the NN. Default true (`--no-nn` turns it off).
    pub enabled: bool,
    /// Input features. Default `delay-line` (the paper's).
    pub input: NnInput,
    /// Delay-line taps. Default 3. Range [1, 6].
    pub taps: usize,
    /// Hidden units `n_H`. Default 6. Range [1, 32].
    pub hidden: usize,
    /// Outputs: must equal the number of joints (the five-bar's 2, the
    /// default).
    pub outputs: usize,
    /// Hidden activation: `sigmoid` (default) or `tanh`.
    pub activation: Activation,
    /// `uniform` (default, the paper's) or `zero-output`.
    pub init: WeightInit,
    /// Half-width of the uniform initial weights. Default 0.5. Range >= 0.
    pub init_range: f64,
    /// Seed of the initial weights. Default 1.
    pub seed: u64,
    /// `Gamma1 = gamma1 I` in 1/s, applied as a continuous-time gain (each
    /// sample adds `T` times the rate). Default 0.04 (paper). Range >= 0.
    pub gamma1: f64,
    /// `Gamma2 = gamma2 I` in 1/s. Default 0.04 (paper). Range >= 0.
    pub gamma2: f64,
    /// Project the output onto the motion subspace. Default false.
    pub project_output: bool,
    /// Weight norm past which the NN freezes (output zero). Default 1000. Range > 0.
    pub weight_norm_bound: f64,
    /// e-modification `kappa` (`crate::compensator::RobustUpdate`); 0 = off
    /// (default). Range >= 0.
    pub e_mod_kappa: f64,
    /// sigma-modification (leakage) `sigma`, dimensionless; 0 = off
    /// (default). Range >= 0.
    pub sigma_mod: f64,
    /// Dead zone on `|Q E2^T s|`: no learning below it; 0 = off (default).
    /// Range >= 0.
    pub dead_zone: f64,
    /// Radius of the norm ball the weights are projected onto; 0 = off
    /// (default). Range 0 or (0, weight_norm_bound].
    pub weight_norm_max: f64,
}

impl Default for NnConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            input: NnInput::DelayLine,
            taps: 3,
            hidden: 6,
            outputs: 2,
            activation: Activation::Sigmoid,
            init: WeightInit::Uniform,
            init_range: 0.5,
            seed: 1,
            gamma1: 0.04,
            gamma2: 0.04,
            project_output: false,
            weight_norm_bound: 1000.0,
            e_mod_kappa: 0.0,
            sigma_mod: 0.0,
            dead_zone: 0.0,
            weight_norm_max: 0.0,
        }
    }
}

/// Keys of `[controller.nominal]`.
pub const NOMINAL_KEYS: DynamicsKeys = DynamicsKeys {
    m11: "controller.nominal.m11",
    m22: "controller.nominal.m22",
    m12: "controller.nominal.m12",
    coriolis: "controller.nominal.coriolis",
};

/// Keys of `[controller.realtime]`.
pub const REALTIME_KEYS: RealtimeKeys = RealtimeKeys {
    fifo_priority: "controller.realtime.fifo_priority",
    spin_margin_us: "controller.realtime.spin_margin_us",
};

impl NnConfig {
    /// How the NN is wired into the law.
    pub fn wiring(&self) -> NnWiring {
        NnWiring {
            input: self.input,
            taps: self.taps,
            project_output: self.project_output,
        }
    }
}

impl ControllerConfig {
    /// The bounds of the measurement checks on a rigid wall, or with
    /// `max_penetration_m` set; a compliant wall's derived limit is added
    /// by the file that knows the wall (`crate::cli::ControllerFile`).
    pub fn plausibility(&self) -> Plausibility {
        Plausibility {
            max_constraint_error_m: self.max_constraint_error_m,
            max_joint_velocity_rad_s: self.max_joint_velocity_rad_s,
            penetration: (self.max_penetration_m > 0.0)
                .then(|| PenetrationLimit::configured(self.max_penetration_m)),
        }
    }

    /// Checks every range of `[controller]` against `run`; the first
    /// violation is returned with its key.
    pub fn validate(&self, run: &RunConfig) -> Result<(), ConfigError> {
        self.validate_for_joints(run, 2)
    }

    /// [`Self::validate`] for a robot of `joints` joints (the NN has one
    /// output per joint).
    pub fn validate_for_joints(&self, run: &RunConfig, joints: usize) -> Result<(), ConfigError> {
        let c = self;
        validate_realtime(&c.realtime, &REALTIME_KEYS)?;
        check(
            "controller.nominal_inertia_scale",
            c.nominal_inertia_scale,
            c.nominal_inertia_scale > 0.0 && c.nominal_inertia_scale <= 10.0,
            "must be in (0, 10]",
        )?;
        check(
            "controller.max_constraint_error_m",
            c.max_constraint_error_m,
            (0.0..=1.0).contains(&c.max_constraint_error_m),
            "must be in [0, 1]",
        )?;
        check(
            "controller.max_penetration_m",
            c.max_penetration_m,
            (0.0..=1.0).contains(&c.max_penetration_m),
            "must be in [0, 1]",
        )?;
        check(
            "controller.max_joint_velocity_rad_s",
            c.max_joint_velocity_rad_s,
            c.max_joint_velocity_rad_s >= 0.0 && c.max_joint_velocity_rad_s.is_finite(),
            "must be >= 0",
        )?;
        let nyquist = 0.5 / run.sample_period_s;
        for (key, hz) in [
            (
                "controller.filters.force_cutoff_hz",
                c.filters.force_cutoff_hz,
            ),
            (
                "controller.filters.velocity_cutoff_hz",
                c.filters.velocity_cutoff_hz,
            ),
            (
                "controller.filters.normal_velocity_cutoff_hz",
                c.filters.normal_velocity_cutoff_hz,
            ),
        ] {
            check(
                key,
                hz,
                hz >= 0.0 && hz < nyquist,
                &format!("must be in [0, 1/(2T) = {nyquist})"),
            )?;
        }
        check(
            "controller.torque_rate_limit_nm_per_s",
            c.torque_rate_limit_nm_per_s,
            c.torque_rate_limit_nm_per_s >= 0.0 && c.torque_rate_limit_nm_per_s.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.torque_limit_nm",
            c.torque_limit_nm,
            c.torque_limit_nm > 0.0 && c.torque_limit_nm.is_finite(),
            "must be > 0 (the plant's torque limit, plant.torque_limit_nm or the bridge's)",
        )?;
        check(
            "controller.refusals_to_fault",
            c.refusals_to_fault,
            (1..=100_000).contains(&c.refusals_to_fault),
            "must be in [1, 100000]",
        )?;
        check(
            "controller.implausible_states_to_fault",
            c.implausible_states_to_fault,
            (1..=100_000).contains(&c.implausible_states_to_fault),
            "must be in [1, 100000]",
        )?;
        check(
            "controller.warm_up_us",
            c.warm_up_us,
            c.warm_up_us <= 500,
            "must be in [0, 500]",
        )?;
        check(
            "controller.max_position_error_m",
            c.max_position_error_m,
            c.max_position_error_m > 0.0,
            "must be > 0",
        )?;
        check(
            "controller.min_jacobian_det",
            c.min_jacobian_det,
            c.min_jacobian_det >= 0.0 && c.min_jacobian_det.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.lost_after_cycles",
            c.lost_after_cycles,
            (1..=100_000).contains(&c.lost_after_cycles),
            "must be in [1, 100000]",
        )?;
        check(
            "controller.lockstep_timeout_s",
            c.lockstep_timeout_s,
            c.lockstep_timeout_s > 0.0 && c.lockstep_timeout_s <= 600.0,
            "must be in (0, 600]",
        )?;
        check(
            "controller.log_interval_s",
            c.log_interval_s,
            c.log_interval_s > 0.0 && c.log_interval_s <= 3600.0,
            "must be in (0, 3600]",
        )?;
        check(
            "controller.lambda1",
            c.lambda1,
            c.lambda1 > 0.0,
            "must be > 0",
        )?;
        check(
            "controller.lambda2",
            c.lambda2,
            c.lambda2 >= 0.0,
            "must be >= 0",
        )?;
        check("controller.k_d", c.k_d, c.k_d > 0.0, "must be > 0")?;
        let k_f_max = 1.0 / run.sample_period_s;
        check(
            "controller.k_f",
            c.k_f,
            c.k_f >= 0.0 && c.k_f < k_f_max,
            &format!("must be in [0, 1/T = {k_f_max})"),
        )?;
        check(
            "controller.k_n",
            c.k_n,
            c.k_n >= 0.0 && c.k_n.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.k_fd",
            c.k_fd,
            (0.0..=0.1).contains(&c.k_fd),
            "must be in [0, 0.1] s",
        )?;
        c.contact.validate()?;
        validate_dynamics(&c.nominal, &NOMINAL_KEYS)?;

        let nn = &c.nn;
        check(
            "controller.nn.taps",
            nn.taps,
            (1..=MAX_TAPS).contains(&nn.taps),
            &format!("must be in [1, {MAX_TAPS}]"),
        )?;
        check(
            "controller.nn.hidden",
            nn.hidden,
            (1..=MAX_HIDDEN).contains(&nn.hidden),
            &format!("must be in [1, {MAX_HIDDEN}]"),
        )?;
        check(
            "controller.nn.outputs",
            nn.outputs,
            nn.outputs == joints,
            &format!("must be {joints} (one per joint)"),
        )?;
        let inputs = nn.wiring().input_count(1);
        check(
            "controller.nn.taps",
            nn.taps,
            inputs <= MAX_INPUTS,
            &format!("gives more than {MAX_INPUTS} inputs"),
        )?;
        check(
            "controller.nn.init_range",
            nn.init_range,
            nn.init_range >= 0.0 && nn.init_range.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.gamma1",
            nn.gamma1,
            nn.gamma1 >= 0.0 && nn.gamma1.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.gamma2",
            nn.gamma2,
            nn.gamma2 >= 0.0 && nn.gamma2.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.weight_norm_bound",
            nn.weight_norm_bound,
            nn.weight_norm_bound > 0.0,
            "must be > 0",
        )?;
        for (key, value) in [
            ("controller.nn.e_mod_kappa", nn.e_mod_kappa),
            ("controller.nn.sigma_mod", nn.sigma_mod),
            ("controller.nn.dead_zone", nn.dead_zone),
        ] {
            check(
                key,
                value,
                value >= 0.0 && value.is_finite(),
                "must be >= 0",
            )?;
        }
        check(
            "controller.nn.weight_norm_max",
            nn.weight_norm_max,
            nn.weight_norm_max >= 0.0 && nn.weight_norm_max <= nn.weight_norm_bound,
            &format!(
                "must be 0 (off) or in (0, controller.nn.weight_norm_bound = {}]",
                nn.weight_norm_bound
            ),
        )?;
        Ok(())
    }
}

/// What the controller loop needs to know for one run: `[controller]`'s
/// supervision and real-time keys in the loop's units (ns), with the run's
/// period and length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSettings {
    /// Lockstep or real time.
    pub mode: Mode,
    /// Sample period in ns.
    pub period_ns: u64,
    /// Control cycles to run.
    pub cycles: u64,
    /// Start of the error window, s.
    pub window_from_s: f64,
    /// Deadline budget (lateness + execution) in ns.
    pub budget_ns: u64,
    /// Sleep until this long before a deadline, then spin to it (0: off), ns.
    pub spin_margin_ns: u64,
    /// Wake this long before a deadline to warm the caches (0: off), ns.
    pub warm_up_ns: u64,
    /// Stale cycles in a row (real time) after which the plant is lost.
    pub lost_after: u32,
    /// How long a lockstep cycle waits for the plant before it is lost, ns.
    pub lockstep_timeout_ns: u64,
    /// Wall time between two statistics log events, ns.
    pub log_interval_ns: u64,
    /// Keep every sample for a CSV.
    pub record: bool,
    /// Exit or wait when the plant is lost.
    pub on_plant_lost: OnPlantLost,
    /// What a returning plant gets.
    pub on_plant_return: OnPlantReturn,
    /// Bounds of the measurement checks.
    pub plausibility: Plausibility,
    /// Implausible states in a row that stop the run.
    pub implausible_states_to_fault: u32,
    /// Refused commands in a row that stop the run.
    pub refusals_to_fault: u32,
    /// The torque limit the law keeps to, N m (for the refusal's message).
    pub torque_limit_nm: f64,
}

impl ControllerSettings {
    /// The settings of `c` for a run `run` in `mode`.
    pub fn from_config(
        c: &ControllerConfig,
        run: &RunConfig,
        mode: Mode,
        window_from_s: f64,
        record: bool,
    ) -> Self {
        let period_ns = run.period_ns();
        Self {
            mode,
            period_ns,
            cycles: run.cycle_count(),
            window_from_s,
            budget_ns: if c.budget_us == 0 {
                period_ns
            } else {
                u64::from(c.budget_us) * 1000
            },
            spin_margin_ns: u64::from(c.realtime.spin_margin_us) * 1000,
            warm_up_ns: u64::from(c.warm_up_us) * 1000,
            lost_after: c.lost_after_cycles,
            lockstep_timeout_ns: (c.lockstep_timeout_s * 1e9) as u64,
            log_interval_ns: (c.log_interval_s * 1e9) as u64,
            record,
            on_plant_lost: c.on_plant_lost,
            on_plant_return: c.on_plant_return,
            plausibility: c.plausibility(),
            implausible_states_to_fault: c.implausible_states_to_fault,
            refusals_to_fault: c.refusals_to_fault,
            torque_limit_nm: c.torque_limit_nm,
        }
    }
}
