//! The in-process sampled-data loop: at each sample `k` the controller reads
//! the plant's state and force at `t_k = k T`, computes `u_k`, and the plant
//! integrates `[t_k, t_k+1]` under `u_k` held constant. The tool composes
//! both sides here without the transport; a lockstep run through the two
//! processes computes the same numbers to the last bit.

use nalgebra::{Vector1, Vector2};
use nncomp_controller::build::FiveBarLaw;
use nncomp_controller::control_law::{ControlFault, ControlOutput, Measurement};
use nncomp_controller::phases::Phase;
use nncomp_controller::tracking::{LawTally, Record, Tracker};
use nncomp_core::trajectory::Desired;
use nncomp_plant::sim::integrator::PlantFault;
use nncomp_plant::sim::SimPlant;

use crate::experiment::Config;

pub use nncomp_controller::tracking::{Run as SimRun, Sample, Summary, WindowStats};

/// Why a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The controller could not compute a torque.
    #[error("controller fault: {0}")]
    Control(#[from] ControlFault),
    /// The plant could not take a step.
    #[error("plant fault: {0}")]
    Plant(#[from] PlantFault),
}

/// One sample of the in-process loop: what was measured, what was desired,
/// what the law computed.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// The plant's state and force at `t_k`.
    pub meas: Measurement<2, 1>,
    /// The trajectory at `t_k`.
    pub desired: Desired<1, 1>,
    /// The law's output, eqs. (24)-(28) with the NN of (32), (38)-(41).
    pub out: ControlOutput<2, 1, 1>,
    /// The torque the plant applied: the law's, or the plant's safe torque
    /// while released (a disabled command).
    pub applied_nm: [f64; 2],
    /// The wrench the sim bridge reads at `t_k` (the wall's force on the
    /// end effector, `lambda n`): what the joint state carries with
    /// `WRENCH_VALID`.
    pub wrench: Option<[f64; 6]>,
}

/// One sample of the in-process loop (see the module's doc): measures the
/// plant at its time `t_k`, runs the law on it and integrates the plant over
/// one sample under the torque held constant. Allocation-free.
pub fn closed_loop_step(
    config: &Config,
    plant: &mut SimPlant,
    law: &mut FiveBarLaw,
) -> Result<Step, SimError> {
    // What the sensors read (the true state when they are off, as in the
    // paper's presets), exactly as the sim bridge reads it.
    let m = plant.measure();
    let desired = config.trajectory.at(m.time_s);
    let meas = Measurement {
        t_s: m.time_s,
        q: Vector2::new(m.q_rad[0], m.q_rad[1]),
        dq: Vector2::new(m.dq_rad_s[0], m.dq_rad_s[1]),
        lambda: Vector1::new(m.contact_force_n),
    };
    let out = law.update(&meas, &desired)?;
    let applied_nm = if out.phase == Phase::Released {
        // A disabled command: the plant's safe torque, as the runtime applies it.
        let p = &config.plant;
        let tau = p.safe_torque.torque(p.safe_damping_nm_s, m.dq_rad_s);
        plant.step(&Vector2::new(tau[0], tau[1]))?;
        tau
    } else {
        plant.step(&out.u)?;
        [out.u[0], out.u[1]]
    };
    Ok(Step {
        meas,
        desired,
        out,
        applied_nm,
        wrench: m.wrench,
    })
}

/// Runs `config` in one process for `config.run.duration_s` and summarises
/// the errors over `[window_from_s, duration]`. `preset` only labels the
/// summary. With `record`, every sample is kept (the vector is allocated once,
/// before the loop). A run with the contact phases on that never made contact
/// fails at its end ([`ControlFault::NoContactMade`]).
pub fn simulate(
    config: &Config,
    preset: &str,
    window_from_s: f64,
    record: bool,
) -> Result<SimRun, SimError> {
    simulate_observed(config, preset, window_from_s, record, |_| {})
}

/// What [`simulate_observed`] shows its observer after each sample.
#[derive(Debug, Clone, Copy)]
pub struct Observed {
    /// The sample's number, from 0.
    pub k: u64,
    /// What was measured, desired and computed.
    pub step: Step,
    /// The tracked errors of the sample (the telemetry's).
    pub record: Record,
    /// Its CSV row.
    pub sample: Sample,
    /// The NN's weight norm after the sample's update.
    pub nn_weight_norm: f64,
}

/// [`simulate`], calling `observe` after each sample (how `nncomp sim
/// --mcap` writes its recording as the run goes).
pub fn simulate_observed(
    config: &Config,
    preset: &str,
    window_from_s: f64,
    record: bool,
    mut observe: impl FnMut(&Observed),
) -> Result<SimRun, SimError> {
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    let period = config.run.sample_period_s;
    let cycles = config.run.cycle_count();
    let mut tracker = Tracker::new(window_from_s, period, cycles, record);
    for k in 0..cycles {
        let step = closed_loop_step(config, &mut plant, &mut law)?;
        let record = tracker.add(step.meas.t_s, &step.desired, step.meas.lambda[0], &step.out);
        observe(&Observed {
            k,
            step,
            record,
            sample: record.sample(),
            nn_weight_norm: law.nn_weight_norm(),
        });
    }
    // With the contact phases on, a run that never made contact fails.
    law.check_contact_made()?;
    Ok(tracker.finish(preset, &config.run, cycles, &LawTally::of(&law)))
}
