//! The pre-flight: the desired path walked over the run at load, so that
//! what could only fail at run time is refused before any cycle runs.
//!
//! Every program that reads a configuration and runs the law (`nncomp
//! sim`, `nncomp run`, each point of `nncomp sweep`, `nncomp-controller`)
//! walks `[trajectory]` on the robot's exact kinematics and the
//! controller's nominal model, every [`WALK_STEP_S`] (a URDF arm every
//! [`ARM_WALK_STEP_S`]; coarser when the walk would take more than
//! [`MAX_WALK_SAMPLES`]), over [`horizon_s`]: the
//! run, or one period of a periodic path when the run is longer. It
//! refuses, naming the `[trajectory]` key and the first time and value
//! where it fails, a path that
//!
//! - starts farther from the robot's start than
//!   [`START_ERROR_FRACTION`] of `controller.max_position_error_m` (the
//!   divergence guard would fire in the first cycles: see the constant);
//! - leaves the reachable surface (inverse kinematics on the constraint
//!   has no solution);
//! - comes within [`SINGULARITY_MARGIN`] of the singularity guard
//!   (`|det [J; P]| < SINGULARITY_MARGIN controller.min_jacobian_det` at
//!   a desired configuration; the measured one wanders about it by the
//!   tracking error);
//! - needs more torque than the plant accepts (`plant.torque_limit_nm`):
//!   the nominal model's torque along the path at zero tracking error
//!   ([`nominal_torque`]). Refused by default; `controller.torque_preflight
//!   = "warn"` lets the run go ahead with a warning ([`TorquePreflight`]).
//!
//! It warns where the law's first cycle, from rest at the start
//! ([`first_cycle_torque`]), commands more than the limit: a path that
//! starts moving asks for a jump in velocity ([`check_torque`]).
//!
//! Set-up only: it allocates (messages) and is not real time. A walk of
//! the paper's path takes a few milliseconds (docs/SAFETY.md).

use nalgebra::{SMatrix, SVector, Vector1, Vector2};
use serde::{Deserialize, Serialize};

use nncomp_core::model::chain::{ChainDescription, SerialChain};
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::model::five_bar::FiveBarKinematics;
use nncomp_core::model::{ConstraintKinematics, RobotDynamics};
use nncomp_core::plane_motion::{DesiredMotion, PlaneMotion};
use nncomp_core::settings::{ConfigError, RunConfig};
use nncomp_core::task_space::{e2, TaskFrame};
use nncomp_core::trajectory::{Desired, ForceProfile, SineTrajectory};

use crate::build;
use crate::control_law::{ControlFault, ControlLaw, Measurement};
use crate::settings::ControllerConfig;

/// The path must keep `|det [J; P]|` at or above this multiple of
/// `controller.min_jacobian_det` (the paper's path stays above 0.2, ten
/// times the default guard of 0.02; the margin leaves room for the
/// tracking error, about which the measured configuration wanders).
pub const SINGULARITY_MARGIN: f64 = 1.5;

/// The desired path may start at most this fraction of
/// `controller.max_position_error_m` from the robot's start. At or past
/// the guard itself the controller stops in its first cycle; below it the
/// law pulls the error in at the rate `Lambda1`, more slowly while the
/// plant rejects or clips its torque, and a start error of most of the
/// guard leaves no room for the overshoot of that transient. A chosen
/// bound, not a measured one: half the guard (0.25 m by default; every
/// preset starts on its path, 0 m).
pub const START_ERROR_FRACTION: f64 = 0.5;

/// The walk's step for the five-bar, s: every millisecond of the run.
pub const WALK_STEP_S: f64 = 0.001;

/// The walk's step for a URDF arm, s: every 5 ms (each sample solves the
/// inverse kinematics by iteration; a 4 s period of the UR5's circle is
/// 801 samples).
pub const ARM_WALK_STEP_S: f64 = 0.005;

/// Most samples of one walk; a longer horizon is walked with a coarser
/// step (a 60 s horizon every 3 ms).
pub const MAX_WALK_SAMPLES: usize = 20_000;

/// What an estimated torque over the plant's limit does
/// (`controller.torque_preflight`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TorquePreflight {
    /// Refuse the configuration, naming the key (the default).
    #[default]
    Refuse,
    /// Warn and run: the plant rejects or clips what is over its limit
    /// (`plant.over_limit`).
    Warn,
}

/// What the walk checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// `controller.min_jacobian_det`.
    pub min_jacobian_det: f64,
    /// `controller.max_position_error_m`.
    pub max_position_error_m: f64,
    /// The smaller of `plant.torque_limit_nm` (what the plant accepts)
    /// and `controller.torque_limit_nm` (where the law clips).
    pub torque_limit_nm: f64,
    /// Which of the two keys that is.
    pub torque_limit_key: &'static str,
    /// `controller.torque_preflight`.
    pub torque: TorquePreflight,
}

/// The largest torque the walk found.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TorquePeak {
    /// `|tau_i|`, N m.
    pub torque_nm: f64,
    /// Which joint, from 0.
    pub joint: usize,
    /// When, s.
    pub at_s: f64,
    /// Of it, the part that presses on the surface (`-J^T lambda_d`), N m.
    pub force_part_nm: f64,
}

/// What a walk that found nothing to refuse measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathWalk {
    /// Samples walked.
    pub samples: usize,
    /// Walked over `[0, horizon_s]`, s.
    pub horizon_s: f64,
    /// Smallest `|det [J; P]|` on the path, and when.
    pub min_det: (f64, f64),
    /// The nominal model's largest torque along the path.
    pub peak: TorquePeak,
    /// The first sample whose torque is over `Limits::torque_limit_nm`,
    /// if any.
    pub first_over: Option<TorquePeak>,
    /// How far the path starts from the robot's start, m (largest
    /// coordinate).
    pub start_error_m: f64,
}

/// Why a path is refused before any torque is looked at.
#[derive(Debug, Clone, PartialEq)]
pub enum PathFault {
    /// The path starts too far from the robot.
    StartTooFar {
        /// `|r_pd(0) - r_p(start)|`, m (largest coordinate).
        error_m: f64,
        /// The bound, m.
        bound_m: f64,
    },
    /// No configuration on the surface reaches `r_pd` at `at_s`.
    Unreachable {
        /// When, s.
        at_s: f64,
        /// The desired position, formatted.
        r_pd: String,
    },
    /// `|det [J; P]|` below the margin at `at_s`.
    NearSingular {
        /// When, s.
        at_s: f64,
        /// The desired position, formatted.
        r_pd: String,
        /// `|det [J; P]|` there.
        det: f64,
        /// The margin's bound.
        bound: f64,
    },
}

/// How far to walk `trajectory` for a run of `duration_s` (`inf`: until
/// stopped): the run, or when it is longer, one period of each periodic
/// part and past every event (the ramp's end, the last step, the last
/// waypoint); at least a second. When the path's and the force's periods
/// differ, at most a minute of them.
pub fn horizon_s(trajectory: &SineTrajectory, duration_s: f64) -> f64 {
    let t = trajectory;
    let period = |f: f64| if f > 0.0 { 1.0 / f } else { 0.0 };
    let mut h: f64 = 1.0;
    match &t.waypoints {
        Some(spline) => h = h.max(spline.end_s() + 1.0),
        None => h = h.max(period(t.frequency_hz)),
    }
    match t.force_profile {
        ForceProfile::Constant => {}
        ForceProfile::Ramp => h = h.max(t.force_ramp_s + 1.0),
        ForceProfile::Sine => {
            let pf = period(t.force_frequency_hz);
            let pp = if t.waypoints.is_some() {
                0.0
            } else {
                period(t.frequency_hz)
            };
            h = if pf > 0.0 && pp > 0.0 && (pf - pp).abs() > 1e-12 {
                h.max(60.0)
            } else {
                h.max(pf)
            };
        }
        ForceProfile::Steps => {
            let last = t.force_steps.last().map_or(0.0, |s| s[0]);
            h = h.max(last + 1.0);
        }
    }
    h.min(duration_s)
}

/// The nominal model's joint torque that holds the robot on the desired
/// path at zero tracking error, and the part of it that presses: eq. (28)
/// with `e_p = e_f = s = 0` (so `r_pr = r_pd`), which is eq. (1) solved
/// for `u` on the path,
///
/// ```text
/// q'  = Q E2^T r_pd'                                   (8), (11)
/// q'' = Q E2^T r_pd'' + dQ/dt E2^T r_pd'
/// u   = M^ q'' + C^ q' + g^ - J^T lambda_d             (28), N m
/// ```
///
/// with `Q`, `dQ/dt` of the exact kinematics at `q` (eqs. 11-12) and
/// `M^`, `C^`, `g^` of the nominal model. Gives `(u, -J^T lambda_d)` and
/// `|det [J; P]|`; `None` where `[J; P]` is singular.
pub fn nominal_torque<D, K, const N: usize, const P: usize>(
    nominal: &D,
    kinematics: &K,
    q: &SVector<f64, N>,
    desired: &Desired<P, 1>,
) -> Option<(SVector<f64, N>, SVector<f64, N>, f64)>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, 1, P>,
{
    let at_rest = TaskFrame::<N, 1, P>::new(kinematics, q, &SVector::zeros()).ok()?;
    let e2t: SMatrix<f64, N, P> = e2::<N, 1, P>().transpose();
    let dq = at_rest.q_map * (e2t * desired.dr_pd);
    let frame = TaskFrame::<N, 1, P>::new(kinematics, q, &dq).ok()?;
    let ddq = frame.q_map * (e2t * desired.ddr_pd) + frame.q_map_dot * (e2t * desired.dr_pd);
    let pressing = -(frame.j.transpose() * desired.lambda_d);
    // `C^ q'` as one product where the model offers it (a serial chain's
    // Newton-Euler pass), else from the matrix (the five-bar).
    let (mass, coriolis_dq, gravity) = match nominal.product_terms(q, &dq, &dq, &frame.trig) {
        Some(t) => (t.mass, t.coriolis_times_v, t.gravity),
        None => {
            let t = nominal.terms(q, &dq, &frame.trig);
            (t.mass, t.coriolis * dq, t.gravity)
        }
    };
    let u = mass * ddq + coriolis_dq + gravity + pressing;
    Some((u, pressing, frame.det_jq.abs()))
}

/// Walks `motion` over `[0, horizon_s]` every `step_s` (coarser past
/// [`MAX_WALK_SAMPLES`]) from the robot's start `q_start`
/// (at rest): the start error first, then at every sample the inverse
/// kinematics (`ik(previous q, r_pd)`, seeded from the last sample's
/// solution, so that the walk follows one branch), the singularity margin
/// and the nominal torque ([`nominal_torque`]). Stops at the first
/// [`PathFault`]. Set-up only.
#[allow(clippy::too_many_arguments)]
pub fn walk<D, K, T, I, const N: usize, const P: usize>(
    nominal: &D,
    kinematics: &K,
    motion: &T,
    mut ik: I,
    q_start: &SVector<f64, N>,
    horizon_s: f64,
    step_s: f64,
    limits: &Limits,
) -> Result<PathWalk, PathFault>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, 1, P>,
    T: DesiredMotion<P>,
    I: FnMut(&SVector<f64, N>, &SVector<f64, P>) -> Option<SVector<f64, N>>,
{
    let start_error_m = (motion.at(0.0).r_pd - kinematics.task_position(q_start)).amax();
    let bound_m = START_ERROR_FRACTION * limits.max_position_error_m;
    // A NaN error is refused too.
    if start_error_m.is_nan() || start_error_m > bound_m {
        return Err(PathFault::StartTooFar {
            error_m: start_error_m,
            bound_m,
        });
    }
    let horizon_s = if horizon_s.is_finite() && horizon_s > 0.0 {
        horizon_s
    } else {
        0.0
    };
    let step_s = step_s.max(horizon_s / MAX_WALK_SAMPLES as f64);
    let samples = (horizon_s / step_s).ceil() as usize + 1;
    let det_bound = SINGULARITY_MARGIN * limits.min_jacobian_det;
    let mut q = *q_start;
    let mut min_det = (f64::INFINITY, 0.0);
    let mut peak = TorquePeak::default();
    let mut first_over = None;
    for k in 0..samples {
        let t_s = (k as f64 * step_s).min(horizon_s);
        let desired = motion.at(t_s);
        let r_pd = || format_position(&desired.r_pd);
        q = ik(&q, &desired.r_pd).ok_or_else(|| PathFault::Unreachable {
            at_s: t_s,
            r_pd: r_pd(),
        })?;
        let Some((u, pressing, det)) = nominal_torque(nominal, kinematics, &q, &desired) else {
            return Err(PathFault::NearSingular {
                at_s: t_s,
                r_pd: r_pd(),
                det: 0.0,
                bound: det_bound,
            });
        };
        if det.is_nan() || det < det_bound {
            return Err(PathFault::NearSingular {
                at_s: t_s,
                r_pd: r_pd(),
                det,
                bound: det_bound,
            });
        }
        if det < min_det.0 {
            min_det = (det, t_s);
        }
        let joint = u.iamax();
        let here = TorquePeak {
            torque_nm: u[joint].abs(),
            joint,
            at_s: t_s,
            force_part_nm: pressing[joint].abs(),
        };
        if here.torque_nm > peak.torque_nm || !here.torque_nm.is_finite() {
            peak = here;
        }
        if first_over.is_none()
            && (here.torque_nm.is_nan() || here.torque_nm > limits.torque_limit_nm)
        {
            first_over = Some(here);
        }
    }
    Ok(PathWalk {
        samples,
        horizon_s,
        min_det,
        peak,
        first_over,
        start_error_m,
    })
}

/// The torque the law commands in its first cycle, from rest at `q_start`
/// with the force it is asked for (`lambda_d(0)`; 0 when `off_surface`,
/// an approach with the contact phases on), and the joint; the fault if
/// its guards stop it there. `law` is a throwaway copy (the sample
/// changes its state). A path that starts moving asks the law for the
/// jump in velocity at once: `s = -r_pd'(0)`, and eq. (28)'s
/// `M^ Q E2^T r_pr''` with `r_pr'' = r_pd'' + Lambda1 r_pd'` and
/// `-K_D Q E2^T s`. Set-up only.
pub fn first_cycle_torque<D, K, const N: usize, const P: usize>(
    mut law: ControlLaw<D, K, N, 1, P>,
    q_start: &SVector<f64, N>,
    desired: &Desired<P, 1>,
    off_surface: bool,
) -> Result<(f64, usize), ControlFault>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, 1, P>,
{
    let meas = Measurement {
        t_s: 0.0,
        q: *q_start,
        dq: SVector::zeros(),
        lambda: if off_surface {
            SVector::zeros()
        } else {
            desired.lambda_d
        },
    };
    let out = law.update(&meas, desired)?;
    let joint = out.u.iamax();
    Ok((out.u[joint].abs(), joint))
}

/// `r_pd` in a message: `0.35 m`, or `[0.1, 0.2, 0.0]` for several
/// coordinates.
fn format_position<const P: usize>(r: &SVector<f64, P>) -> String {
    if P == 1 {
        format!("{:.4} m", r[0])
    } else {
        let parts: Vec<String> = r.iter().map(|x| format!("{x:.4}")).collect();
        format!("[{}]", parts.join(", "))
    }
}

/// The `[trajectory]` key that sets where the path goes at `at_s`, and its
/// value: the waypoints, else the offset at the start (the five-bar; a
/// URDF arm's path starts at its start), else the amplitude (the sine's,
/// or the circle's radius).
fn path_key(t: &SineTrajectory, at_s: f64, has_offset: bool) -> (&'static str, String) {
    if let Some(path) = &t.waypoints_csv {
        ("trajectory.waypoints_csv", format!("\"{path}\""))
    } else if has_offset && (at_s == 0.0 || t.amplitude_m == 0.0 || t.frequency_hz == 0.0) {
        ("trajectory.offset_m", t.offset_m.to_string())
    } else {
        ("trajectory.amplitude_m", t.amplitude_m.to_string())
    }
}

/// The `[trajectory]` key behind a torque: the force's when pressing is
/// the larger part of it, else the path's speed (its frequency or its
/// waypoints); a path that does not move over the limit names the limit.
fn torque_key(
    t: &SineTrajectory,
    pressing_dominates: bool,
    limit_key: &'static str,
) -> (&'static str, String) {
    if pressing_dominates {
        match t.force_profile {
            ForceProfile::Steps => ("trajectory.force_steps", format!("{:?}", t.force_steps)),
            _ => ("trajectory.force_n", t.force_n.to_string()),
        }
    } else if let Some(path) = &t.waypoints_csv {
        ("trajectory.waypoints_csv", format!("\"{path}\""))
    } else if t.frequency_hz > 0.0 && t.amplitude_m > 0.0 {
        ("trajectory.frequency_hz", t.frequency_hz.to_string())
    } else {
        (limit_key, String::new())
    }
}

/// The refusal of `fault` as a configuration error naming its key;
/// `start` describes the robot's start (`plant.initial_position_m =
/// 0.35 m`), `has_offset` whether `trajectory.offset_m` is read (the
/// five-bar).
pub fn refusal(
    fault: &PathFault,
    trajectory: &SineTrajectory,
    start: &str,
    has_offset: bool,
) -> ConfigError {
    match fault {
        PathFault::StartTooFar { error_m, bound_m } => {
            let (key, value) = path_key(trajectory, 0.0, has_offset);
            ConfigError::OutOfRange {
                key,
                value,
                expected: format!(
                    "starts the desired path {error_m:.4} m from the robot's start ({start}), \
                     more than the controller absorbs ({START_ERROR_FRACTION} of \
                     controller.max_position_error_m, {bound_m} m): the position-error guard \
                     would stop it at once (docs/SAFETY.md, \"The pre-flight\")"
                ),
            }
        }
        PathFault::Unreachable { at_s, r_pd } => {
            let (key, value) = path_key(trajectory, *at_s, has_offset);
            ConfigError::OutOfRange {
                key,
                value,
                expected: format!(
                    "takes the desired path off the reachable surface at t = {at_s:.3} s \
                     (r_pd = {r_pd}: no configuration on the surface reaches it)"
                ),
            }
        }
        PathFault::NearSingular {
            at_s,
            r_pd,
            det,
            bound,
        } => {
            let (key, value) = path_key(trajectory, *at_s, has_offset);
            ConfigError::OutOfRange {
                key,
                value,
                expected: format!(
                    "takes the desired path within the singularity guard's margin at t = {at_s:.3} s \
                     (r_pd = {r_pd}: |det [J; P]| = {det:.4}, below {SINGULARITY_MARGIN} x \
                     controller.min_jacobian_det = {bound:.4})"
                ),
            }
        }
    }
}

/// The torques of a walk and of the first cycle against the plant's
/// limit, and the warnings they give:
///
/// - the nominal model's along the path over the limit is refused, naming
///   the key, or with `controller.torque_preflight = "warn"` a warning:
///   every cycle of that stretch would be rejected or clipped;
/// - the first cycle's over the limit is a warning only: the jump from
///   rest lasts a few cycles, and a plant that rejects one applies the
///   safe torque for that sample while the law goes on (the robust
///   envelope's 0.25 m at 0.5 Hz commands 50.4 N m in its first cycle and
///   holds the envelope, docs/SAFETY.md).
pub fn check_torque(
    walk: &PathWalk,
    first_cycle: (f64, usize),
    trajectory: &SineTrajectory,
    limits: &Limits,
) -> Result<Vec<String>, ConfigError> {
    let limit = limits.torque_limit_nm;
    let over = format!("over {} = {limit} N m", limits.torque_limit_key);
    let mut warnings = Vec::new();
    if let Some(p) = &walk.first_over {
        let (key, value) = torque_key(
            trajectory,
            p.force_part_nm > 0.5 * p.torque_nm,
            limits.torque_limit_key,
        );
        let what = format!(
            "asks the nominal model for |tau_{}| = {:.1} N m at t = {:.3} s on the path \
             ({:.1} N m of it pressing on the surface; at most {:.1} N m, at t = {:.3} s)",
            p.joint + 1,
            p.torque_nm,
            p.at_s,
            p.force_part_nm,
            walk.peak.torque_nm,
            walk.peak.at_s
        );
        match limits.torque {
            TorquePreflight::Warn => warnings.push(format!(
                "`{key}` = {value} {what}, {over}; running anyway (controller.torque_preflight = \"warn\")"
            )),
            TorquePreflight::Refuse => {
                return Err(ConfigError::OutOfRange {
                    key,
                    value,
                    expected: format!(
                        "{what}, {over}: the plant would reject or clip it; lower the path's \
                         speed or force, or set controller.torque_preflight = \"warn\" to run \
                         anyway"
                    ),
                })
            }
        }
    }
    let (first_nm, first_joint) = first_cycle;
    if first_nm.is_nan() || first_nm > limit {
        let (key, value) = torque_key(trajectory, false, limits.torque_limit_key);
        warnings.push(format!(
            "`{key}` = {value} makes the law command |tau_{}| = {first_nm:.1} N m in its first \
             cycle, from rest at the start (the path starts moving at once), {over}: the plant \
             rejects or clips the first commands",
            first_joint + 1
        ));
    }
    Ok(warnings)
}

/// What the pre-flight needs of the plant's side of the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSide {
    /// The five-bar's start along the wall, `plant.initial_position_m`, m
    /// (a URDF arm starts at its home).
    pub initial_position_m: f64,
    /// `plant.torque_limit_nm`.
    pub torque_limit_nm: f64,
    /// The plant starts off the surface (`plant.initial_gap_m > 0`), to be
    /// approached with the contact phases.
    pub off_surface: bool,
}

/// What a pre-flight that refused nothing found.
#[derive(Debug, Clone, PartialEq)]
pub struct Preflight {
    /// The walk's figures.
    pub walk: PathWalk,
    /// The first cycle's largest torque, N m.
    pub first_cycle_nm: f64,
    /// The torque warnings: the path's with `controller.torque_preflight
    /// = "warn"`, the first cycle's always ([`check_torque`]).
    pub warnings: Vec<String>,
}

/// The limits of `c` against `plant`: the torque bound is the smaller of
/// the plant's and the controller's own.
fn limits_of(c: &ControllerConfig, plant: &PlantSide) -> Limits {
    let (torque_limit_nm, torque_limit_key) = if c.torque_limit_nm < plant.torque_limit_nm {
        (c.torque_limit_nm, "controller.torque_limit_nm")
    } else {
        (plant.torque_limit_nm, "plant.torque_limit_nm")
    };
    Limits {
        min_jacobian_det: c.min_jacobian_det,
        max_position_error_m: c.max_position_error_m,
        torque_limit_nm,
        torque_limit_key,
        torque: c.torque_preflight,
    }
}

/// A first cycle the law's guards stop, as the refusal naming the key.
fn first_cycle_refusal(
    fault: ControlFault,
    trajectory: &SineTrajectory,
    has_offset: bool,
) -> ConfigError {
    let (key, value) = path_key(trajectory, 0.0, has_offset);
    ConfigError::OutOfRange {
        key,
        value,
        expected: format!("stops the controller in its first cycle: {fault}"),
    }
}

/// The pre-flight of the five-bar: `[trajectory]` on `robot` with the
/// nominal model and the guards of `c`, from the plant's start at rest at
/// `plant.initial_position_m`. Set-up only.
pub fn five_bar(
    c: &ControllerConfig,
    robot: &FiveBarKinematics,
    run: &RunConfig,
    trajectory: &SineTrajectory,
    plant: &PlantSide,
) -> Result<Preflight, ConfigError> {
    let limits = limits_of(c, plant);
    let start = format!("plant.initial_position_m = {} m", plant.initial_position_m);
    let q0 = robot
        .inverse_kinematics_on_constraint(&Vector1::new(plant.initial_position_m))
        .ok_or_else(|| ConfigError::OutOfRange {
            key: "plant.initial_position_m",
            value: plant.initial_position_m.to_string(),
            expected: "is not reachable on the wall (or singular)".into(),
        })?;
    let walk = walk(
        &c.nominal,
        robot,
        trajectory,
        |_: &Vector2<f64>, r| robot.inverse_kinematics_on_constraint(r),
        &q0,
        horizon_s(trajectory, run.duration_s),
        WALK_STEP_S,
        &limits,
    )
    .map_err(|f| refusal(&f, trajectory, &start, true))?;
    let law = build::control_law(c, robot, run);
    let first = first_cycle_torque(law, &q0, &trajectory.at(0.0), plant.off_surface)
        .map_err(|f| first_cycle_refusal(f, trajectory, true))?;
    let warnings = check_torque(&walk, first, trajectory, &limits)?;
    Ok(Preflight {
        walk,
        first_cycle_nm: first.0,
        warnings,
    })
}

/// The pre-flight of a URDF arm: `[trajectory]` about the arm's start
/// (its home on the surface) with the nominal chain `nominal` and the
/// guards of `c`, each sample's inverse kinematics seeded from the last.
/// Set-up only.
pub fn arm<const N: usize, const P: usize>(
    c: &ControllerConfig,
    nominal: &ChainDescription,
    arm: ConstrainedArm<N, P>,
    run: &RunConfig,
    trajectory: &SineTrajectory,
    plant: &PlantSide,
) -> Result<Preflight, ConfigError> {
    let limits = limits_of(c, plant);
    let chain = SerialChain::<N>::new(nominal).map_err(|e| ConfigError::OutOfRange {
        key: "robot.urdf",
        value: "(the nominal chain)".into(),
        expected: format!("does not build: {e}"),
    })?;
    let home = arm.home();
    let motion = PlaneMotion {
        start: arm.task_position(&home),
        trajectory: trajectory.clone(),
    };
    let walk = walk(
        &chain,
        &arm,
        &motion,
        |seed: &SVector<f64, N>, r| arm.inverse_kinematics_from(seed, r),
        &home,
        horizon_s(trajectory, run.duration_s),
        ARM_WALK_STEP_S,
        &limits,
    )
    .map_err(|f| refusal(&f, trajectory, "the home pose, robot.home_q_rad", false))?;
    let law = build::law_for(c, chain, arm, run);
    let first = first_cycle_torque(law, &home, &motion.at(0.0), plant.off_surface)
        .map_err(|f| first_cycle_refusal(f, trajectory, false))?;
    let warnings = check_torque(&walk, first, trajectory, &limits)?;
    Ok(Preflight {
        walk,
        first_cycle_nm: first.0,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nncomp_core::model::five_bar::FiveBarDynamics;

    #[test]
    fn the_torque_bound_is_the_smaller_of_the_plants_and_the_controllers_limit() {
        let plant = PlantSide {
            initial_position_m: 0.35,
            torque_limit_nm: 50.0,
            off_surface: false,
        };
        let mut c = crate::settings::ControllerConfig {
            torque_limit_nm: 20.0,
            ..Default::default()
        };
        let l = limits_of(&c, &plant);
        assert_eq!(
            (l.torque_limit_nm, l.torque_limit_key),
            (20.0, "controller.torque_limit_nm")
        );
        c.torque_limit_nm = 80.0;
        let l = limits_of(&c, &plant);
        assert_eq!(
            (l.torque_limit_nm, l.torque_limit_key),
            (50.0, "plant.torque_limit_nm")
        );
    }

    fn limits() -> Limits {
        Limits {
            min_jacobian_det: 0.02,
            max_position_error_m: 0.5,
            torque_limit_nm: 50.0,
            torque_limit_key: "plant.torque_limit_nm",
            torque: TorquePreflight::Refuse,
        }
    }

    fn walk_five_bar(t: &SineTrajectory, duration_s: f64) -> Result<PathWalk, PathFault> {
        let k = FiveBarKinematics::PAPER;
        let q0 = k
            .inverse_kinematics_on_constraint(&nalgebra::Vector1::new(0.35))
            .unwrap();
        walk(
            &FiveBarDynamics::NOMINAL_CASE1,
            &k,
            t,
            |_: &Vector2<f64>, r| k.inverse_kinematics_on_constraint(r),
            &q0,
            horizon_s(t, duration_s),
            WALK_STEP_S,
            &limits(),
        )
    }

    #[test]
    fn the_paper_s_path_passes_with_room() {
        let w = walk_five_bar(&SineTrajectory::default(), 12.0).expect("passes");
        assert!(w.min_det.0 > 0.1, "{w:?}");
        assert!(w.peak.torque_nm > 0.1 && w.peak.torque_nm < 50.0, "{w:?}");
        assert!(w.start_error_m < 1e-12, "{w:?}");
        // One period of 4 s at 1 ms.
        assert_eq!(w.samples, 4001);
    }

    #[test]
    fn the_nominal_torque_at_rest_is_the_pressing_torque() {
        let k = FiveBarKinematics::PAPER;
        let q = k
            .inverse_kinematics_on_constraint(&nalgebra::Vector1::new(0.2))
            .unwrap();
        let d = Desired {
            r_pd: nalgebra::Vector1::new(0.2),
            dr_pd: nalgebra::Vector1::zeros(),
            ddr_pd: nalgebra::Vector1::zeros(),
            lambda_d: nalgebra::Vector1::new(10.0),
        };
        let (u, pressing, _) = nominal_torque(&FiveBarDynamics::NOMINAL_CASE1, &k, &q, &d).unwrap();
        assert_eq!(u, pressing, "no motion, no gravity: only -J^T lambda_d");
        let j = k.constraint_jacobian(&q);
        assert!((pressing + j.transpose() * 10.0).amax() < 1e-12);
    }

    #[test]
    fn a_path_off_the_wall_and_one_near_a_singularity_are_found_where_they_fail() {
        let far = SineTrajectory {
            offset_m: 1.5,
            ..SineTrajectory::default()
        };
        assert!(matches!(
            walk_five_bar(&far, 12.0),
            Err(PathFault::StartTooFar { error_m, .. }) if (error_m - 1.15).abs() < 1e-9
        ));
        let wide = SineTrajectory {
            amplitude_m: 0.9,
            ..SineTrajectory::default()
        };
        match walk_five_bar(&wide, 12.0) {
            Err(PathFault::NearSingular { at_s, det, .. }) => {
                // The run stopped at 2.376 s on |det| = 0.0036 < 0.02; the
                // margin finds it earlier.
                assert!(at_s > 1.0 && at_s < 2.376, "{at_s}");
                assert!(det < 0.03, "{det}");
            }
            other => panic!("{other:?}"),
        }
        let off = SineTrajectory {
            amplitude_m: 1.2,
            ..SineTrajectory::default()
        };
        let err = walk_five_bar(&off, 12.0).unwrap_err();
        let msg = refusal(&err, &off, "test", true).to_string();
        assert!(
            msg.contains("trajectory.amplitude_m") && msg.contains("1.2"),
            "{msg}"
        );
    }

    #[test]
    fn the_horizon_is_the_run_or_a_period() {
        let t = SineTrajectory::default();
        assert_eq!(horizon_s(&t, 2.0), 2.0);
        assert_eq!(horizon_s(&t, 60.0), 4.0);
        assert_eq!(horizon_s(&t, f64::INFINITY), 4.0);
        let ramp = SineTrajectory {
            force_profile: ForceProfile::Ramp,
            force_ramp_s: 9.0,
            ..SineTrajectory::default()
        };
        assert_eq!(horizon_s(&ramp, f64::INFINITY), 10.0);
    }

    #[test]
    fn a_fast_path_is_refused_on_torque_and_warned_with_the_override() {
        let fast = SineTrajectory {
            frequency_hz: 3.0,
            ..SineTrajectory::default()
        };
        let w = walk_five_bar(&fast, 12.0).expect("reachable");
        assert!(w.peak.torque_nm > 50.0, "{w:?}");
        let err = check_torque(&w, (0.0, 0), &fast, &limits())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("trajectory.frequency_hz") && err.contains("torque_preflight"),
            "{err}"
        );
        let warn = Limits {
            torque: TorquePreflight::Warn,
            ..limits()
        };
        let notes = check_torque(&w, (0.0, 0), &fast, &warn).unwrap();
        assert!(
            notes.len() == 1 && notes[0].contains("running anyway"),
            "{notes:?}"
        );
        let slow = SineTrajectory::default();
        let w = walk_five_bar(&slow, 12.0).expect("passes");
        let notes = check_torque(&w, (60.0, 1), &slow, &limits()).unwrap();
        assert!(
            notes.len() == 1 && notes[0].contains("|tau_2| = 60.0 N m in its first cycle"),
            "a first cycle over the limit is warned, not refused: {notes:?}"
        );
    }

    /// Regression (issue 23): `offset_m = 1.5` ran and stopped at t = 0
    /// with "the loop diverged"; at the law's first sample the guard now
    /// says where the path starts, and only later "diverged".
    #[test]
    fn a_guard_at_the_first_sample_says_the_path_starts_away_not_diverged() {
        let k = FiveBarKinematics::PAPER;
        let run = RunConfig::default();
        let mut law = build::control_law(&ControllerConfig::default(), &k, &run);
        let q = k
            .inverse_kinematics_on_constraint(&Vector1::new(0.35))
            .unwrap();
        let meas = |t_s| Measurement {
            t_s,
            q,
            dq: Vector2::zeros(),
            lambda: Vector1::new(10.0),
        };
        let at = |r: f64| Desired {
            r_pd: Vector1::new(r),
            dr_pd: Vector1::zeros(),
            ddr_pd: Vector1::zeros(),
            lambda_d: Vector1::new(10.0),
        };
        let first = law.clone().update(&meas(0.0), &at(1.5)).unwrap_err();
        assert!(
            matches!(first, ControlFault::PathStartsAway { .. }),
            "{first:?}"
        );
        let text = first.to_string();
        assert!(
            text.contains("1.1500 m from the robot") && !text.contains("diverged"),
            "{text}"
        );
        law.update(&meas(0.0), &at(0.35)).expect("on the path");
        let later = law.update(&meas(0.001), &at(1.5)).unwrap_err();
        assert!(
            matches!(later, ControlFault::PositionErrorTooLarge { .. })
                && later.to_string().contains("diverged"),
            "{later}"
        );
        law.reset(true);
        let restarted = law.update(&meas(0.002), &at(1.5)).unwrap_err();
        assert!(
            matches!(restarted, ControlFault::PathStartsAway { .. }),
            "{restarted:?}"
        );
    }
}
