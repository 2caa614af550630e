//! What a run is measured by: the tracking statistics over the error
//! window, accumulated one cycle at a time in constant space, and the
//! recorded samples. The in-process simulator and the controller daemon
//! both use [`Tracker`], so their summaries come from the same code.

use serde::Serialize;

use nncomp_core::model::{ConstraintKinematics, RobotDynamics};
use nncomp_core::settings::RunConfig;
use nncomp_core::trajectory::Desired;
use nncomp_core::wire::{Checked, Telemetry, LAYOUT_VERSION, MAX_JOINTS, MAX_TASK_COORDINATES};

use crate::control_law::{ControlLaw, ControlOutput};

/// One row of the recorded time series (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Sample {
    /// Time in s.
    pub t: f64,
    /// Position along the wall in m.
    pub r_p: f64,
    /// Desired position in m.
    pub r_pd: f64,
    /// Measured contact force in N.
    pub lambda: f64,
    /// Desired contact force in N.
    pub lambda_d: f64,
    /// Position error in m.
    pub e_p: f64,
    /// Force error `lambda - lambda_d` in N, of the measured force (not of
    /// the low-passed force the law may use).
    pub force_error: f64,
    /// Filtered error `s` in m/s.
    pub s: f64,
    /// NN output, joint 1, in N m.
    pub v1: f64,
    /// NN output, joint 2, in N m.
    pub v2: f64,
    /// Torque command, joint 1, in N m.
    pub u1: f64,
    /// Torque command, joint 2, in N m.
    pub u2: f64,
    /// Contact phase, the telemetry's code (`nncomp_core::wire::phase`).
    pub phase: u32,
}

/// What a telemetry sample carries besides its [`Sample`]: who and when.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TelemetryIds {
    /// `nncomp_core::wire::telemetry_flags`.
    pub flags: u16,
    /// The command this cycle published.
    pub command_sequence: u64,
    /// The joint state this cycle read.
    pub state_sequence: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub stamp_ns: u64,
    /// The NN's weight norm.
    pub nn_weight_norm: f64,
    /// Release minus deadline, ns (0 in lockstep).
    pub wake_lateness_ns: u64,
    /// Release to the command's publication, ns.
    pub execution_ns: u64,
    /// Contacts lost since the start.
    pub contacts_lost: u32,
}

impl Sample {
    /// The CSV row of a telemetry sample: the inverse of
    /// [`Record::telemetry`] for the five-bar.
    pub fn from_telemetry(t: &Telemetry) -> Self {
        Self {
            t: t.time_s,
            r_p: t.r_p[0],
            r_pd: t.r_pd[0],
            lambda: t.lambda_n,
            lambda_d: t.lambda_d_n,
            e_p: t.e_p[0],
            force_error: t.force_error_n,
            s: t.s[0],
            v1: t.v_nm[0],
            v2: t.v_nm[1],
            u1: t.u_nm[0],
            u2: t.u_nm[1],
            phase: t.phase,
        }
    }
}

/// One cycle of any robot in the wire's sizes: `joints` joints, `tasks`
/// free task coordinates, the slots above them 0. What the telemetry
/// carries; [`Record::sample`] is the five-bar's CSV row. Allocation-free,
/// `Copy`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// Time in s.
    pub t: f64,
    /// Joints `N`.
    pub joints: u32,
    /// Free task coordinates `P`.
    pub tasks: u32,
    /// Free task coordinates `r_p` (m, rad for angles).
    pub r_p: [f64; MAX_TASK_COORDINATES],
    /// Desired `r_pd`.
    pub r_pd: [f64; MAX_TASK_COORDINATES],
    /// `e_p = r_p - r_pd`.
    pub e_p: [f64; MAX_TASK_COORDINATES],
    /// Filtered error `s`.
    pub s: [f64; MAX_TASK_COORDINATES],
    /// The constraint coordinate `r_f` (`Phi`), m.
    pub r_f: f64,
    /// Measured contact force, N.
    pub lambda: f64,
    /// Desired contact force, N.
    pub lambda_d: f64,
    /// `lambda - lambda_d` of the measured force, N.
    pub force_error: f64,
    /// NN output per joint, N m.
    pub v: [f64; MAX_JOINTS],
    /// Torque command per joint, N m.
    pub u: [f64; MAX_JOINTS],
    /// Contact phase, the telemetry's code (`nncomp_core::wire::phase`).
    pub phase: u32,
}

/// `values` in the first slots of a wire array, the rest 0.
fn slots<const K: usize, const W: usize>(values: &nalgebra::SVector<f64, K>) -> [f64; W] {
    let mut out = [0.0; W];
    out[..K].copy_from_slice(values.as_slice());
    out
}

impl Record {
    /// The record of one cycle: the state's time `t_s`, the desired values,
    /// the measured force `lambda` and what the law computed.
    pub fn of<const N: usize, const P: usize>(
        t_s: f64,
        desired: &Desired<P, 1>,
        lambda: f64,
        out: &ControlOutput<N, 1, P>,
    ) -> Self {
        Self {
            t: t_s,
            joints: N as u32,
            tasks: P as u32,
            r_p: slots(&out.r_p),
            r_pd: slots(&desired.r_pd),
            e_p: slots(&out.e_p),
            s: slots(&out.s),
            r_f: out.r_f[0],
            lambda,
            lambda_d: desired.lambda_d[0],
            // The measured force's error (the law's own may be filtered).
            force_error: lambda - desired.lambda_d[0],
            v: slots(&out.v),
            u: slots(&out.u),
            phase: out.phase.wire(),
        }
    }

    /// The record a telemetry sample carries: the inverse of
    /// [`Record::telemetry`].
    pub fn from_telemetry(t: &Telemetry) -> Self {
        Self {
            t: t.time_s,
            joints: t.joint_count,
            tasks: t.task_count,
            r_p: t.r_p,
            r_pd: t.r_pd,
            e_p: t.e_p,
            s: t.s,
            r_f: 0.0,
            lambda: t.lambda_n,
            lambda_d: t.lambda_d_n,
            force_error: t.force_error_n,
            v: t.v_nm,
            u: t.u_nm,
            phase: t.phase,
        }
    }

    /// The record of a five-bar CSV row (2 joints, 1 free coordinate;
    /// `r_f` is not in the row: 0).
    pub fn from_sample(s: &Sample) -> Self {
        let mut r = Self {
            t: s.t,
            joints: 2,
            tasks: 1,
            lambda: s.lambda,
            lambda_d: s.lambda_d,
            force_error: s.force_error,
            phase: s.phase,
            ..Self::default()
        };
        (r.r_p[0], r.r_pd[0], r.e_p[0], r.s[0]) = (s.r_p, s.r_pd, s.e_p, s.s);
        (r.v[0], r.v[1], r.u[0], r.u[1]) = (s.v1, s.v2, s.u1, s.u2);
        r
    }

    /// The CSV row: the first free coordinate and the first two joints
    /// (all of the five-bar).
    pub fn sample(&self) -> Sample {
        Sample {
            t: self.t,
            r_p: self.r_p[0],
            r_pd: self.r_pd[0],
            lambda: self.lambda,
            lambda_d: self.lambda_d,
            e_p: self.e_p[0],
            force_error: self.force_error,
            s: self.s[0],
            v1: self.v[0],
            v2: self.v[1],
            u1: self.u[0],
            u2: self.u[1],
            phase: self.phase,
        }
    }

    /// The telemetry payload of this cycle (docs/CONTRACT.md, `Telemetry`);
    /// the times in ns saturate at `u32::MAX`. Allocation-free.
    pub fn telemetry(&self, ids: &TelemetryIds) -> Telemetry {
        let ns = |v: u64| v.min(u64::from(u32::MAX)) as u32;
        Telemetry {
            magic: Telemetry::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: ids.flags,
            command_sequence: ids.command_sequence,
            state_sequence: ids.state_sequence,
            stamp_ns: ids.stamp_ns,
            time_s: self.t,
            joint_count: self.joints,
            task_count: self.tasks,
            r_p: self.r_p,
            r_pd: self.r_pd,
            e_p: self.e_p,
            s: self.s,
            lambda_n: self.lambda,
            lambda_d_n: self.lambda_d,
            force_error_n: self.force_error,
            v_nm: self.v,
            u_nm: self.u,
            nn_weight_norm: ids.nn_weight_norm,
            wake_lateness_ns: ns(ids.wake_lateness_ns),
            execution_ns: ns(ids.execution_ns),
            phase: self.phase,
            contacts_lost: ids.contacts_lost,
        }
    }
}

/// What a run's summary takes from the law at its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTally {
    /// Whether the law has an NN.
    pub has_nn: bool,
    /// The norm of all NN weights (0 without NN).
    pub nn_weight_norm: f64,
    /// Whether the NN froze.
    pub nn_frozen: bool,
    /// Contacts made (1 without the phases).
    pub contacts_made: u32,
    /// Contacts lost (0 without the phases).
    pub contacts_lost: u32,
}

impl LawTally {
    /// The tally of `law`.
    pub fn of<D, K, const N: usize, const M: usize, const P: usize>(
        law: &ControlLaw<D, K, N, M, P>,
    ) -> Self
    where
        D: RobotDynamics<N>,
        K: ConstraintKinematics<N, M, P>,
    {
        Self {
            has_nn: law.has_nn(),
            nn_weight_norm: law.nn_weight_norm(),
            nn_frozen: law.nn_frozen().is_some(),
            contacts_made: law.phases().map_or(1, |p| p.contacts_made()),
            contacts_lost: law.phases().map_or(0, |p| p.contacts_lost()),
        }
    }
}

/// What a run is summarised by (the `--json` object of `nncomp sim`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    /// Preset the run was built from.
    pub preset: String,
    /// Whether the NN was in the loop.
    pub nn: bool,
    /// Simulated duration in s.
    pub duration_s: f64,
    /// Start of the error window in s.
    pub window_from_s: f64,
    /// Control cycles run.
    pub cycles: u64,
    /// RMS of `e_p` over the window in m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_error_rms_m: f64,
    /// Max of `|e_p|` over the window in m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_error_max_m: f64,
    /// RMS of `lambda - lambda_d` over the window in N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub force_error_rms_n: f64,
    /// Max of `|lambda - lambda_d|` over the window in N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub force_error_max_n: f64,
    /// RMS of `s` over the window in m/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub s_rms: f64,
    /// Max `|Phi|` over the whole run in m.
    pub constraint_drift_max_m: f64,
    /// Norm of all NN weights at the end (0 without NN).
    pub nn_weight_norm: f64,
    /// Whether the NN froze (non-finite weights or norm bound).
    pub nn_frozen: bool,
    /// Largest magnitude `|lambda|` of the measured contact force over the
    /// whole run in N (the force's sign is the wall's side,
    /// docs/CONTRACT.md "Units, clocks and signs").
    #[serde(default)]
    pub force_peak_n: f64,
    /// Contacts made (`controller.contact.phases`; 1 without the phases).
    #[serde(default)]
    pub contacts_made: u32,
    /// Contacts lost (0 without the phases).
    #[serde(default)]
    pub contacts_lost: u32,
    /// A URDF arm's own numbers (absent for the five-bar).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<ArmTracking>,
    /// Why the error window holds no sample, when it holds none (the run
    /// ended before it, or no cycle ran); the window's figures are then
    /// not numbers (`null` in JSON), never a 0 that reads as perfect
    /// tracking. Absent when the window has samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_empty: Option<String>,
}

/// A figure that is `null` in JSON (an empty window's) reads back as NaN.
fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// What a run of a URDF arm adds to its [`Summary`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ArmTracking {
    /// Every free coordinate's error over the window, as one RMS norm (m
    /// and rad mixed).
    #[serde(deserialize_with = "f64_or_nan")]
    pub task_error_rms: f64,
    /// The smallest contact force in the window, N (> 0: pressing
    /// throughout).
    #[serde(deserialize_with = "f64_or_nan")]
    pub force_min_n: f64,
    /// The largest `|tau_i|` commanded over the whole run, N m.
    pub torque_max_nm: f64,
}

/// Running sums of the error statistics over a time window; constant size.
#[derive(Debug, Clone, Copy, Default)]
pub struct WindowStats {
    count: u64,
    e_p_sq: f64,
    e_p_max: f64,
    force_sq: f64,
    force_max: f64,
    s_sq: f64,
    drift_max: f64,
    force_peak: f64,
    task_sq: f64,
    force_min: f64,
    torque_max: f64,
    /// The time of the last record, s.
    last_t: f64,
}

impl WindowStats {
    /// Adds a record; `in_window` says whether it counts for the error
    /// sums (the constraint drift, the force peak and the torque count
    /// always). The position error is along the path's first `path`
    /// coordinates (1: along a line; 2: a circle in a plane), `s` the first
    /// coordinate's.
    pub fn add(&mut self, r: &Record, path: usize, in_window: bool) {
        self.last_t = r.t;
        self.drift_max = self.drift_max.max(r.r_f.abs());
        self.force_peak = self.force_peak.max(r.lambda.abs());
        let joints = r.joints as usize;
        self.torque_max = r.u[..joints]
            .iter()
            .fold(self.torque_max, |m, u| m.max(u.abs()));
        if in_window {
            self.count += 1;
            let e = &r.e_p;
            let (e_sq, e_abs) = if path >= 2 {
                let sq = e[0] * e[0] + e[1] * e[1];
                (sq, sq.sqrt())
            } else {
                (e[0] * e[0], e[0].abs())
            };
            self.e_p_sq += e_sq;
            self.e_p_max = self.e_p_max.max(e_abs);
            self.force_sq += r.force_error * r.force_error;
            self.force_max = self.force_max.max(r.force_error.abs());
            self.s_sq += r.s[0] * r.s[0];
            self.task_sq += e[..r.tasks as usize].iter().map(|x| x * x).sum::<f64>();
            self.force_min = if self.count == 1 {
                r.lambda
            } else {
                self.force_min.min(r.lambda)
            };
        }
    }

    /// The RMS of `n` squares summing to `sum_sq`; NaN for none (an empty
    /// window has no figure).
    fn rms(sum_sq: f64, n: u64) -> f64 {
        if n == 0 {
            f64::NAN
        } else {
            (sum_sq / n as f64).sqrt()
        }
    }

    /// `value`, or NaN for an empty window.
    fn or_nan(value: f64, n: u64) -> f64 {
        if n == 0 {
            f64::NAN
        } else {
            value
        }
    }
}

/// A finished run: its summary and, if recorded, its samples.
#[derive(Debug, Clone)]
pub struct Run {
    /// The summary numbers.
    pub summary: Summary,
    /// Every sample's CSV row of the first free coordinate and the first
    /// two joints (all of the five-bar), when recording was asked for
    /// (empty otherwise).
    pub samples: Vec<Sample>,
    /// Every sample in full (any robot), when recording was asked for.
    pub records: Vec<Record>,
}

/// Accumulates the tracking statistics (and optionally the samples) of a
/// run, one control cycle at a time. The in-process simulator and the
/// controller daemon both use it, so their summaries are computed by the
/// same code.
#[derive(Debug, Clone)]
pub struct Tracker {
    stats: WindowStats,
    /// The path's coordinates the position error is taken along.
    path: usize,
    /// Whether the summary carries [`ArmTracking`].
    arm: bool,
    window_from_s: f64,
    period_s: f64,
    records: Vec<Record>,
    record: bool,
}

impl Tracker {
    /// A tracker for up to `cycles` cycles; with `record`, room for every
    /// sample is allocated here, so that [`Tracker::add`] never allocates.
    pub fn new(window_from_s: f64, period_s: f64, cycles: u64, record: bool) -> Self {
        Self {
            stats: WindowStats::default(),
            path: 1,
            arm: false,
            window_from_s,
            period_s,
            records: Vec::with_capacity(if record { cycles as usize } else { 0 }),
            record,
        }
    }

    /// The tracker of a URDF arm: the position error along the path's
    /// first `path` coordinates (2 for a circle), and the summary with
    /// [`ArmTracking`].
    pub fn for_arm(mut self, path: usize) -> Self {
        self.path = path;
        self.arm = true;
        self
    }

    /// Adds one cycle: the time of the state, the desired values, the
    /// measured force and what the law computed. Real-time safe while fewer
    /// than `cycles` samples have been added.
    pub fn add<const N: usize, const P: usize>(
        &mut self,
        t_s: f64,
        desired: &Desired<P, 1>,
        lambda: f64,
        out: &ControlOutput<N, 1, P>,
    ) -> Record {
        let record = Record::of(t_s, desired, lambda, out);
        self.add_record(&record);
        record
    }

    /// Adds one cycle's record. Real-time safe while fewer than `cycles`
    /// samples have been added.
    pub fn add_record(&mut self, record: &Record) {
        let in_window = record.t >= self.window_from_s - 1e-9 * self.period_s;
        self.stats.add(record, self.path, in_window);
        if self.record && self.records.len() < self.records.capacity() {
            self.records.push(*record);
        }
    }

    /// The summary of what was added, and the samples.
    pub fn finish(self, preset: &str, run: &RunConfig, cycles: u64, law: &LawTally) -> Run {
        let (stats, n) = (self.stats, self.stats.count);
        Run {
            summary: Summary {
                preset: preset.to_owned(),
                nn: law.has_nn,
                // A run until stopped reports how long it ran.
                duration_s: if run.duration_s.is_finite() {
                    run.duration_s
                } else {
                    cycles as f64 * run.sample_period_s
                },
                window_from_s: self.window_from_s,
                cycles,
                position_error_rms_m: WindowStats::rms(stats.e_p_sq, n),
                position_error_max_m: WindowStats::or_nan(stats.e_p_max, n),
                force_error_rms_n: WindowStats::rms(stats.force_sq, n),
                force_error_max_n: WindowStats::or_nan(stats.force_max, n),
                s_rms: WindowStats::rms(stats.s_sq, n),
                constraint_drift_max_m: stats.drift_max,
                nn_weight_norm: law.nn_weight_norm,
                nn_frozen: law.nn_frozen,
                force_peak_n: stats.force_peak,
                // No cycle, no contact (the law's 1 means "started on the
                // surface", which a run that never started did not).
                contacts_made: if cycles == 0 { 0 } else { law.contacts_made },
                contacts_lost: law.contacts_lost,
                arm: self.arm.then(|| ArmTracking {
                    task_error_rms: WindowStats::rms(stats.task_sq, n),
                    force_min_n: if n == 0 { f64::NAN } else { stats.force_min },
                    torque_max_nm: stats.torque_max,
                }),
                window_empty: (n == 0).then(|| {
                    if cycles == 0 {
                        "no cycle ran: no joint state was used".to_owned()
                    } else {
                        format!(
                            "the run ended at t = {:.3} s, before the window from {} s",
                            stats.last_t, self.window_from_s
                        )
                    }
                }),
            },
            samples: self.records.iter().map(Record::sample).collect(),
            records: self.records,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;

    fn output<const N: usize, const P: usize>(base: f64) -> ControlOutput<N, 1, P> {
        let ramp = |k: usize, o: f64| base + o + k as f64;
        ControlOutput {
            u: SVector::from_fn(|i, _| ramp(i, 10.0)),
            v: SVector::from_fn(|i, _| ramp(i, 20.0)),
            r_p: SVector::from_fn(|i, _| ramp(i, 0.5)),
            e_p: SVector::from_fn(|i, _| ramp(i, 0.25)),
            force_error: SVector::repeat(0.0),
            e_f: SVector::repeat(0.0),
            s: SVector::from_fn(|i, _| ramp(i, 0.75)),
            r_f: SVector::repeat(-0.125),
            phase: crate::phases::Phase::Contact,
        }
    }

    fn desired<const P: usize>() -> Desired<P, 1> {
        Desired {
            r_pd: SVector::from_fn(|i, _| 0.1 * i as f64),
            dr_pd: SVector::zeros(),
            ddr_pd: SVector::zeros(),
            lambda_d: SVector::repeat(10.0),
        }
    }

    #[test]
    fn the_five_bar_s_record_is_its_csv_row_through_the_telemetry() {
        let r = Record::of(1.5, &desired::<1>(), 9.5, &output::<2, 1>(1.0));
        let t = r.telemetry(&TelemetryIds::default());
        assert_eq!((t.joint_count, t.task_count), (2, 1));
        assert_eq!(Sample::from_telemetry(&t), r.sample());
        assert_eq!(r.sample().force_error, -0.5);
        assert_eq!((r.sample().u1, r.sample().u2), (11.0, 12.0));
        assert!(t.u_nm[2..].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn a_six_joint_record_fills_six_joints_and_five_coordinates() {
        let r = Record::of(0.5, &desired::<5>(), 10.0, &output::<6, 5>(0.0));
        let t = r.telemetry(&TelemetryIds::default());
        assert_eq!((t.joint_count, t.task_count), (6, 5));
        assert_eq!(t.u_nm[..7], [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 0.0]);
        assert_eq!(t.r_pd[..6], [0.0, 0.1, 0.2, 0.30000000000000004, 0.4, 0.0]);
        assert_eq!(t.e_p[4], 4.25);
        assert_eq!(t.e_p[5], 0.0);
    }

    #[test]
    fn an_arm_s_error_is_along_its_path_and_its_torque_over_all_joints() {
        let r = Record::of(1.0, &desired::<5>(), 10.0, &output::<6, 5>(0.0));
        let run = RunConfig::default();
        let tally = LawTally {
            has_nn: false,
            nn_weight_norm: 0.0,
            nn_frozen: false,
            contacts_made: 1,
            contacts_lost: 0,
        };
        let mut circle = Tracker::new(0.0, 1e-3, 1, false).for_arm(2);
        circle.add_record(&r);
        let s = circle.finish("", &run, 1, &tally).summary;
        // e_p = (0.25, 1.25, ...): the circle's error is the first two's norm.
        assert_eq!(
            s.position_error_rms_m,
            (0.25f64 * 0.25 + 1.25 * 1.25).sqrt()
        );
        let arm = s.arm.expect("an arm's summary");
        assert_eq!(arm.torque_max_nm, 15.0, "joint 6's torque counts");
        assert_eq!(arm.force_min_n, 10.0);
        let task: f64 = (0..5).map(|i| (0.25 + i as f64).powi(2)).sum();
        assert!((arm.task_error_rms - task.sqrt()).abs() < 1e-15);
        let mut line = Tracker::new(0.0, 1e-3, 1, false);
        line.add_record(&r);
        let s = line.finish("", &run, 1, &tally).summary;
        assert_eq!(s.position_error_rms_m, 0.25, "the five-bar's: e_p[0]");
        assert!(s.arm.is_none());
    }
}
