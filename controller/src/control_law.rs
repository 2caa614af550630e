//! The control law of Section 3 (eqs. 24-28) with the NN compensator of
//! Section 4 in the loop.
//!
//! One call of [`ControlLaw::update`] is one sample: it reads the measured
//! joint state and contact force, updates the force integral and the combined
//! reference, evaluates the model-based torque from the *nominal* dynamics,
//! adds the NN output and lets the NN learn from `s`.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::compensator::{Compensator, FreezeReason, MAX_INPUTS};
use crate::filters::Shaping;
use crate::phases::{approach_torque, Decision, Phase, PhaseChange, PhaseSettings, Phases};
use nncomp_core::model::{ConstraintKinematics, RobotDynamics};
use nncomp_core::task_space::{e2, ReducedDynamics, SingularConfiguration, TaskFrame};
use nncomp_core::trajectory::Desired;

/// Most taps of the delay-line input.
pub const MAX_TAPS: usize = 6;

/// Scalar gains of eqs. (26)-(28). Each matrix gain is the scalar times the
/// identity: `Lambda1 = lambda1 I`, `Lambda2 = lambda2 [I 0]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// `Lambda1` in 1/s, eq. (26).
    pub lambda1: f64,
    /// `Lambda2` in m/(N s^2), eq. (26): how the force integral bends the
    /// position reference.
    pub lambda2: f64,
    /// Gain `K_D` of the damping term `-K_D Q E2^T s` of eq. (28), printed
    /// as an implicit 1 (N m s/m).
    pub k_d: f64,
    /// Integral force gain `K_F` in 1/s of `r2 = lambda_d - K_F e_f` (NOTES.md
    /// finding 3; 0 is the plain reading `r2 = lambda_d`).
    pub k_f: f64,
    /// Damping along the wall normal `K_N` in N s/m, the term
    /// `-J^T K_N r_f'` (not in the paper, 0 = off): on a rigid wall
    /// `r_f' = J q' = 0`, but against a compliant wall the law leaves the
    /// normal direction to the wall's own damping. `r_f'` is taken from the
    /// filtered velocity, low-passed once more by
    /// `controller.filters.normal_velocity_cutoff_hz` where set.
    pub k_n: f64,
    /// Damping along the wall normal taken from the force, `K_FD` in s:
    /// the term `+J^T K_FD lambda_f'` with `lambda_f` the low-passed force
    /// differenced over one sample (not in the paper, 0 = off). On a wall
    /// of stiffness `k` it is a normal damping of `K_FD k` N s/m, so it
    /// grows with the wall's stiffness; the force sensor resolves the
    /// normal motion on a stiff wall far finer than the encoders do
    /// (docs/REALISM.md, "The robust presets on other contacts").
    pub k_fd: f64,
    /// Whether the measured force error feeds the reference acceleration
    /// `r_pr''` (eq. 26 differentiated, the paper) or is left out of it
    /// (docs/ROBUSTNESS.md: it closes a one-sample loop through the wall).
    pub force_feedthrough: ForceFeedthrough,
}

/// What `r_pr''` carries of the force error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceFeedthrough {
    /// `r_pr'' = r_pd'' - Lambda1 (r_p' - r_pd') - Lambda2 (lambda - lambda_d)`,
    /// the exact derivative of `r_pr'` (the paper).
    #[default]
    Measured,
    /// `r_pr'' = r_pd'' - Lambda1 (r_p' - r_pd')`: the force error still
    /// bends `r_pr'` through `e_f`, but reaches the torque only through the
    /// integral, not sample by sample (not in the paper).
    None,
}

/// Bounds past which the law refuses to go on (divergence guards).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guards {
    /// Largest `|e_p|` accepted, m.
    pub max_position_error_m: f64,
    /// Smallest `|det [J; P]|` accepted (distance from a singularity).
    pub min_jacobian_det: f64,
}

impl Guards {
    /// No guard at all.
    pub const NONE: Self = Self {
        max_position_error_m: f64::INFINITY,
        min_jacobian_det: 0.0,
    };
}

/// What the network sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NnInput {
    /// The paper's tapped delay line `[r_pr(t - k + 1), ..., r_pr(t)]` of the
    /// combined reference, in samples (Section 5).
    #[default]
    DelayLine,
    /// `[r_p, r_pr', r_pr'']`, the arguments the theory section gives the
    /// uncertainty `eta` (eq. 30), with the measured position.
    ReferenceState,
}

/// How the NN is wired into the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NnWiring {
    /// Input features.
    pub input: NnInput,
    /// Number of delay-line taps (for [`NnInput::DelayLine`]).
    pub taps: usize,
    /// Project the NN output onto the motion subspace,
    /// `v <- (I - J^T E1 Q^T) v` (NOTES.md finding 2).
    pub project_output: bool,
}

impl NnWiring {
    /// Number of network inputs for a robot with `p` free coordinates.
    pub fn input_count(&self, p: usize) -> usize {
        match self.input {
            NnInput::DelayLine => self.taps * p,
            NnInput::ReferenceState => 3 * p,
        }
    }
}

/// What the controller reads at a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize, const M: usize> {
    /// Time of the sample in s.
    pub t_s: f64,
    /// Joint angles in rad.
    pub q: SVector<f64, N>,
    /// Joint velocities in rad/s.
    pub dq: SVector<f64, N>,
    /// Measured contact force in N.
    pub lambda: SVector<f64, M>,
}

/// Everything one sample of the law computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput<const N: usize, const M: usize, const P: usize> {
    /// Joint torque command `u` in N m, eq. (28).
    pub u: SVector<f64, N>,
    /// NN output `v` in N m as added to `u` (after projection; zero without NN).
    pub v: SVector<f64, N>,
    /// Task position `r_p` in m.
    pub r_p: SVector<f64, P>,
    /// Position error `e_p = r_p - r_pd` in m, eq. (24).
    pub e_p: SVector<f64, P>,
    /// Instantaneous force error `lambda - lambda_d` in N.
    pub force_error: SVector<f64, M>,
    /// Accumulated force error `e_f` in N s, eq. (25).
    pub e_f: SVector<f64, M>,
    /// Filtered error `s` in m/s, eq. (27).
    pub s: SVector<f64, P>,
    /// Constraint value `r_f` at the measured state in m.
    pub r_f: SVector<f64, M>,
    /// The contact phase of this sample ([`Phase::Contact`] throughout
    /// when the phases are off).
    pub phase: Phase,
}

/// Why the law could not produce a torque.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlFault {
    /// `[J; P]` is singular at the measured state.
    #[error(transparent)]
    Singular(#[from] SingularConfiguration),
    /// The measurement contains NaN or infinity.
    #[error("measurement is not finite at t = {t_s} s")]
    NonFiniteMeasurement {
        /// Time of the sample in s.
        t_s: f64,
    },
    /// The computed torque is not finite.
    #[error("computed torque is not finite at t = {t_s} s")]
    NonFiniteTorque {
        /// Time of the sample in s.
        t_s: f64,
    },
    /// The tracking error passed its guard: the loop has diverged.
    #[error("position error {e_p_m:.4} m exceeds the guard of {limit_m} m at t = {t_s} s: the loop diverged")]
    PositionErrorTooLarge {
        /// `e_p` in m.
        e_p_m: f64,
        /// The guard in m.
        limit_m: f64,
        /// Time of the sample in s.
        t_s: f64,
    },
    /// The position-error guard fired at the law's first sample (the
    /// start, or the first after a reset): the desired path is not where
    /// the robot is, nothing diverged.
    #[error("the desired path is {e_p_m:.4} m from the robot at the first sample (t = {t_s} s), past the position-error guard of {limit_m} m: the path does not start where the robot is (the loop never ran; docs/SAFETY.md, \"The pre-flight\")")]
    PathStartsAway {
        /// `e_p` in m.
        e_p_m: f64,
        /// The guard in m.
        limit_m: f64,
        /// Time of the sample in s.
        t_s: f64,
    },
    /// The approach's set-point went past its travel without finding the wall.
    #[error("no contact after an approach of {travel_m:.4} m at t = {t_s} s: no wall where one was expected")]
    NoContact {
        /// How far the set-point travelled, m.
        travel_m: f64,
        /// Time of the sample in s.
        t_s: f64,
    },
    /// The run ended, with the contact phases on, without ever making
    /// contact: the law never ran, and the force was never tracked.
    #[error("no contact made: the run ended (last sample at t = {t_s} s) before the filtered contact force (positive when pressing, docs/CONTRACT.md \"Units, clocks and signs\") reached controller.contact.contact_force_n = {contact_force_n} N; its largest was {pressing_peak_n:.3} N")]
    NoContactMade {
        /// Time of the last sample, s.
        t_s: f64,
        /// The largest filtered pressing force seen, N.
        pressing_peak_n: f64,
        /// The threshold it had to reach, N.
        contact_force_n: f64,
    },
    /// The configuration is close to a singularity of `[J; P]`.
    #[error("|det [J; P]| = {:.4} is below the guard of {limit} at t = {t_s} s: too close to a singular configuration", det.abs())]
    NearSingular {
        /// `det [J; P]`.
        det: f64,
        /// The guard.
        limit: f64,
        /// Time of the sample in s.
        t_s: f64,
    },
}

/// The controller's state between samples: the force integral, the combined
/// reference and its delay line, and the NN.
#[derive(Debug, Clone)]
pub struct ControlLaw<D, K, const N: usize, const M: usize, const P: usize> {
    nominal: D,
    kinematics: K,
    gains: Gains,
    sample_period_s: f64,
    wiring: NnWiring,
    nn: Option<Compensator<N>>,
    guards: Guards,
    e_f: SVector<f64, M>,
    r_pr: SVector<f64, P>,
    /// Last `MAX_TAPS` values of `r_pr`, newest at `history[0]`.
    history: [SVector<f64, P>; MAX_TAPS],
    started: bool,
    /// No sample has reached the guards since the start or the last
    /// reset (a position error there is where the path starts, not a
    /// divergence).
    first_sample: bool,
    /// Measurement filters and torque-rate limit (off: the paper's law).
    shaping: Shaping<N, M>,
    /// Hold the force integral this sample (anti-windup): the torque was
    /// held back by the rate limit, or the plant reported it clipped.
    hold_integral: bool,
    /// Contact phases (`None`: the paper's law from the first sample).
    phases: Option<Phases<N, M>>,
    /// This sample's rate of the filtered force, N/s (zero without `k_fd`).
    force_rate: SVector<f64, M>,
    /// This sample's normal velocity `J q'` for `k_n`, m/s, filtered as
    /// `controller.filters.normal_velocity_cutoff_hz` says.
    normal_velocity: SVector<f64, M>,
    /// The largest `|u_i|` commanded, N m (`controller.torque_limit_nm`,
    /// the plant's limit as the controller knows it; infinite: none).
    torque_limit_nm: f64,
    /// Samples whose torque the limit clipped (anti-windup held the force
    /// integral and the NN's learning on each).
    saturated_samples: u64,
}

impl<D, K, const N: usize, const M: usize, const P: usize> ControlLaw<D, K, N, M, P>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, M, P>,
{
    /// A law with the given nominal model, exact kinematics and gains; `nn`
    /// is `None` for the loop without compensator.
    pub fn new(
        nominal: D,
        kinematics: K,
        gains: Gains,
        sample_period_s: f64,
        wiring: NnWiring,
        nn: Option<Compensator<N>>,
    ) -> Self {
        Self {
            nominal,
            kinematics,
            gains,
            sample_period_s,
            wiring: NnWiring {
                taps: wiring.taps.clamp(1, MAX_TAPS),
                ..wiring
            },
            nn,
            guards: Guards::NONE,
            e_f: SVector::zeros(),
            r_pr: SVector::zeros(),
            history: [SVector::zeros(); MAX_TAPS],
            started: false,
            first_sample: true,
            shaping: Shaping::NONE,
            hold_integral: false,
            phases: None,
            force_rate: SVector::zeros(),
            normal_velocity: SVector::zeros(),
            torque_limit_nm: f64::INFINITY,
            saturated_samples: 0,
        }
    }

    /// The same law with its torque kept within `limit_nm` on every joint
    /// (`controller.torque_limit_nm`): a torque over it is clipped to it,
    /// and on a clipped sample the force integral (eq. 25) and the NN's
    /// weights (eqs. 38-41) are not updated (anti-windup by conditional
    /// integration). A law whose torque stays within the limit computes
    /// what it computed without one, to the bit.
    pub fn with_torque_limit(mut self, limit_nm: f64) -> Self {
        self.torque_limit_nm = limit_nm;
        self
    }

    /// The torque limit, N m (infinite: none).
    pub fn torque_limit_nm(&self) -> f64 {
        self.torque_limit_nm
    }

    /// Samples whose torque the limit clipped so far.
    pub fn saturated_samples(&self) -> u64 {
        self.saturated_samples
    }

    /// The same law behind the contact phases (`crate::phases`): approach,
    /// bumpless transfer, loss of contact.
    pub fn with_phases(mut self, settings: PhaseSettings) -> Self {
        self.phases = Some(Phases::new(settings));
        self
    }

    /// The contact phases, if the law has them.
    pub fn phases(&self) -> Option<&Phases<N, M>> {
        self.phases.as_ref()
    }

    /// What the end of a run says about the contact: with the phases on, a
    /// run that never made contact ends with [`ControlFault::NoContactMade`]
    /// (the simulation's and the controller daemon's end-of-run error).
    pub fn check_contact_made(&self) -> Result<(), ControlFault> {
        let Some(p) = self.phases.as_ref() else {
            return Ok(());
        };
        p.check_contact_made()
            .map_err(|(t_s, pressing_peak_n)| ControlFault::NoContactMade {
                t_s,
                pressing_peak_n,
                contact_force_n: p.contact_force_n(),
            })
    }

    /// The change of phase of the last sample, once (for the log).
    pub fn take_phase_change(&mut self) -> Option<PhaseChange> {
        self.phases.as_mut().and_then(Phases::take_change)
    }

    /// The same law with measurement filters and a torque-rate limit.
    pub fn with_shaping(mut self, shaping: Shaping<N, M>) -> Self {
        self.shaping = shaping;
        self
    }

    /// The plant reported the last torque clipped (`TORQUE_SATURATED`): the
    /// next sample holds the force integral (anti-windup). Has an effect
    /// only when the shaping is on, so the paper's law stays unchanged.
    pub fn note_saturated(&mut self, saturated: bool) {
        if self.shaping.is_on() {
            self.hold_integral |= saturated;
        }
    }

    /// The same law with divergence guards.
    pub fn with_guards(mut self, guards: Guards) -> Self {
        self.guards = guards;
        self
    }

    /// The compensator, if the law has one.
    pub fn compensator(&self) -> Option<&Compensator<N>> {
        self.nn.as_ref()
    }

    /// Forgets the force integral, the combined reference and its delay
    /// line, so that the next sample starts the law afresh (after the plant
    /// came back). With `keep_weights` the NN keeps what it learned;
    /// otherwise it is rebuilt with its initial weights.
    pub fn reset(&mut self, keep_weights: bool) {
        self.first_sample = true;
        self.shaping.reset();
        self.restart_integrators();
        if let Some(p) = self.phases.as_mut() {
            p.restart();
        }
        if !keep_weights {
            if let Some(nn) = self.nn.as_mut() {
                *nn = Compensator::new(*nn.spec());
            }
        }
    }

    /// The force integral, the combined reference and its delay line start
    /// again (the filters and the NN go on).
    fn restart_integrators(&mut self) {
        self.hold_integral = false;
        self.e_f = SVector::zeros();
        self.r_pr = SVector::zeros();
        self.history = [SVector::zeros(); MAX_TAPS];
        self.started = false;
    }

    /// `Phi(q)`, m, signed (negative into the wall; the exact kinematics,
    /// eqs. 2-3): of several constraints the one farthest off.
    pub fn constraint_m(&self, q: &SVector<f64, N>) -> f64 {
        let phi = self.kinematics.constraint(q);
        phi[phi.iamax()]
    }

    /// Whether the law runs with the NN compensator.
    pub fn has_nn(&self) -> bool {
        self.nn.is_some()
    }

    /// Norm of the NN weights (0 without NN).
    pub fn nn_weight_norm(&self) -> f64 {
        self.nn.as_ref().map_or(0.0, Compensator::weight_norm)
    }

    /// Why the NN froze, if it did.
    pub fn nn_frozen(&self) -> Option<FreezeReason> {
        self.nn.as_ref().and_then(Compensator::frozen)
    }

    /// One sample of eqs. (24)-(28) and of the update laws (38)-(41):
    ///
    /// ```text
    /// e_p    = r_p - r_pd                                           (24)
    /// e_f   += T (lambda - lambda_d)                                (25)
    /// r_pr'  = r_pd' - Lambda1 e_p - Lambda2 e_f                    (26)
    /// s      = r_p' - r_pr'                                         (27)
    /// r_pr'' = r_pd'' - Lambda1 (r_p' - r_pd') - Lambda2 (lambda - lambda_d)
    /// u      = M^ Q E2^T r_pr'' + C1^ E2^T r_pr' + g^
    ///          - J^T r2 - K_D Q E2^T s + v                          (28)
    /// r2     = lambda_d - K_F e_f
    /// ```
    ///
    /// `M^`, `C1^ = M^ dQ/dt + C^ Q` and `g^` come from the nominal model;
    /// `Q`, `J` from the exact kinematics. The NN output `v` uses the weights
    /// from before this sample; then the weights learn from `e = Q E2^T s`.
    ///
    /// With [`Shaping`] on (`crate::filters`; off by default) the measured
    /// force and velocity are low-passed first, `u` is rate-limited last,
    /// and eq. (25) is held for a sample after the limit or the plant's
    /// clipping held the torque back (anti-windup): a deviation from the
    /// paper, for noisy sensors and drives with a torque-rate limit.
    ///
    /// Real-time safe: no allocation, no I/O, no locks.
    pub fn update(
        &mut self,
        meas: &Measurement<N, M>,
        desired: &Desired<P, M>,
    ) -> Result<ControlOutput<N, M, P>, ControlFault> {
        let finite = meas.t_s.is_finite()
            && meas
                .q
                .iter()
                .chain(meas.dq.iter())
                .chain(meas.lambda.iter())
                .all(|x| x.is_finite());
        if !finite {
            return Err(ControlFault::NonFiniteMeasurement { t_s: meas.t_s });
        }
        let filtered;
        let meas = if self.shaping.is_on() {
            let mut m = *meas;
            if let Some(f) = self.shaping.force.as_mut() {
                m.lambda = f.apply(&m.lambda);
            }
            if let Some(f) = self.shaping.velocity.as_mut() {
                m.dq = f.apply(&m.dq);
            }
            if let Some(r) = self.shaping.force_rate.as_mut() {
                self.force_rate = r.apply(&m.lambda);
            }
            filtered = m;
            &filtered
        } else {
            meas
        };
        if self.phases.as_ref().map(Phases::phase) == Some(Phase::Released) {
            // Released for good: the plant's safe torque; neither the law nor
            // its guards are in the loop any more.
            let r_p = self.kinematics.task_position(&meas.q);
            return Ok(ControlOutput {
                u: SVector::zeros(),
                v: SVector::zeros(),
                r_p,
                e_p: r_p - desired.r_pd,
                force_error: meas.lambda - desired.lambda_d,
                e_f: SVector::zeros(),
                s: SVector::zeros(),
                r_f: self.kinematics.constraint(&meas.q),
                phase: Phase::Released,
            });
        }
        let frame = TaskFrame::<N, M, P>::new(&self.kinematics, &meas.q, &meas.dq)?;

        // The normal velocity of the damping `k_n`, low-passed once more if
        // asked, every sample so that the law starts on a settled filter.
        let dr_f = frame.j * meas.dq;
        self.normal_velocity = match self.shaping.normal_velocity.as_mut() {
            Some(f) => f.apply(&dr_f),
            None => dr_f,
        };
        let det = frame.det_jq;
        if det.abs() < self.guards.min_jacobian_det {
            return Err(ControlFault::NearSingular {
                det,
                limit: self.guards.min_jacobian_det,
                t_s: meas.t_s,
            });
        }
        let e_p = frame.r_p - desired.r_pd;
        let first_sample = std::mem::replace(&mut self.first_sample, false);
        if e_p.amax() > self.guards.max_position_error_m {
            if first_sample {
                return Err(ControlFault::PathStartsAway {
                    e_p_m: e_p.amax(),
                    limit_m: self.guards.max_position_error_m,
                    t_s: meas.t_s,
                });
            }
            return Err(ControlFault::PositionErrorTooLarge {
                e_p_m: e_p.amax(),
                limit_m: self.guards.max_position_error_m,
                t_s: meas.t_s,
            });
        }
        let decision = match self.phases.as_mut() {
            None => Decision::Law { restart: false },
            Some(p) => p.decide(meas.t_s, &meas.lambda, &frame.r_f, &desired.lambda_d),
        };
        match decision {
            Decision::Law { restart } => {
                if restart {
                    self.restart_integrators();
                }
                let law_desired = match self.phases.as_ref() {
                    Some(p) => p.law_desired(desired),
                    None => *desired,
                };
                let mut out = self.law(meas, &law_desired, &frame, e_p)?;
                if let Some(p) = self.phases.as_mut() {
                    out.u = p.law_torque(&out.u, restart);
                    out.phase = p.phase();
                }
                out.u = self.limit_rate(&out.u);
                // The rate limit and the transfer's blend stay between
                // torques within the limit; clip once more, so that no
                // command ever leaves the limit.
                clip(&mut out.u, self.torque_limit_nm);
                Ok(out)
            }
            Decision::Approach => self.approach(meas, desired, &frame, e_p),
            Decision::Released => {
                self.restart_integrators();
                Ok(self.idle_output(
                    meas,
                    desired,
                    &frame,
                    e_p,
                    SVector::zeros(),
                    Phase::Released,
                ))
            }
        }
    }

    /// The rate limit of the shaping on the torque to command, and the
    /// anti-windup flag for the next sample.
    fn limit_rate(&mut self, u: &SVector<f64, N>) -> SVector<f64, N> {
        self.hold_integral = false;
        match self.shaping.rate.as_mut() {
            Some(rate) => {
                let (limited, held_back) = rate.apply(u);
                self.hold_integral = held_back;
                limited
            }
            None => *u,
        }
    }

    /// A sample outside the law (approach or released): what telemetry
    /// shows, with the law's own quantities at zero.
    fn idle_output(
        &self,
        meas: &Measurement<N, M>,
        desired: &Desired<P, M>,
        frame: &TaskFrame<N, M, P>,
        e_p: SVector<f64, P>,
        u: SVector<f64, N>,
        phase: Phase,
    ) -> ControlOutput<N, M, P> {
        ControlOutput {
            u,
            v: SVector::zeros(),
            r_p: frame.r_p,
            e_p,
            force_error: meas.lambda - desired.lambda_d,
            e_f: SVector::zeros(),
            s: SVector::zeros(),
            r_f: frame.r_f,
            phase,
        }
    }

    /// One approach sample (`crate::phases`): the set-point moves on, the
    /// PD torque is computed and rate-limited; the law waits.
    fn approach(
        &mut self,
        meas: &Measurement<N, M>,
        desired: &Desired<P, M>,
        frame: &TaskFrame<N, M, P>,
        e_p: SVector<f64, P>,
    ) -> Result<ControlOutput<N, M, P>, ControlFault> {
        self.restart_integrators();
        let Some(phases) = self.phases.as_mut() else {
            unreachable!("an approach needs the phases");
        };
        let set_point = phases
            .advance_set_point(self.sample_period_s, &desired.lambda_d)
            .map_err(|travel_m| ControlFault::NoContact {
                travel_m,
                t_s: meas.t_s,
            })?;
        let velocity = phases.approach_velocity(&desired.lambda_d);
        let u = approach_torque(
            &self.nominal,
            frame,
            &meas.q,
            &meas.dq,
            desired,
            &set_point,
            &velocity,
            self.gains.lambda1,
        );
        if u.iter().any(|x| !x.is_finite()) {
            return Err(ControlFault::NonFiniteTorque { t_s: meas.t_s });
        }
        let mut u = u;
        if clip(&mut u, self.torque_limit_nm) {
            self.saturated_samples += 1;
        }
        let u = self.limit_rate(&u);
        if let Some(p) = self.phases.as_mut() {
            p.note_approach_torque(&u);
        }
        Ok(self.idle_output(meas, desired, frame, e_p, u, Phase::Approach))
    }

    /// Eqs. (25)-(28) and the NN on a measurement already filtered, before
    /// the rate limit; commits the law's state.
    fn law(
        &mut self,
        meas: &Measurement<N, M>,
        desired: &Desired<P, M>,
        frame: &TaskFrame<N, M, P>,
        e_p: SVector<f64, P>,
    ) -> Result<ControlOutput<N, M, P>, ControlFault> {
        let t = self.sample_period_s;
        let lambda1 = SMatrix::<f64, P, P>::identity() * self.gains.lambda1;
        let lambda2 = SMatrix::<f64, P, M>::identity() * self.gains.lambda2;
        let force_error = meas.lambda - desired.lambda_d;
        let e_f = if self.hold_integral {
            self.e_f
        } else {
            self.e_f + force_error * t
        };
        let dr_pr = desired.dr_pd - lambda1 * e_p - lambda2 * e_f;
        let s = frame.dr_p - dr_pr;
        let ddr_pr = match self.gains.force_feedthrough {
            ForceFeedthrough::Measured => {
                desired.ddr_pd - lambda1 * (frame.dr_p - desired.dr_pd) - lambda2 * force_error
            }
            ForceFeedthrough::None => desired.ddr_pd - lambda1 * (frame.dr_p - desired.dr_pd),
        };
        let r_pr = if self.started {
            self.r_pr + dr_pr * t
        } else {
            self.history = [frame.r_p; MAX_TAPS];
            frame.r_p
        };

        let e2t = e2::<N, M, P>().transpose();
        let q_e2t = frame.q_e2t();
        // Eq. (28)'s `C1 E2^T r_pr'` with `C1 = M dQ/dt + C Q` (eq. 14):
        // from `C` times one vector where the robot offers it (a serial
        // chain), else from the matrices (the five-bar, as printed).
        let w = e2t * dr_pr;
        let (mass, c1_term, gravity) =
            match self
                .nominal
                .product_terms(&meas.q, &meas.dq, &(frame.q_map * w), &frame.trig)
            {
                Some(t) => (
                    t.mass,
                    t.mass * (frame.q_map_dot * w) + t.coriolis_times_v,
                    t.gravity,
                ),
                None => {
                    let nominal = ReducedDynamics::new(&self.nominal, frame, &meas.q, &meas.dq);
                    (nominal.mass, nominal.c1 * e2t * dr_pr, nominal.gravity)
                }
            };
        let r2 = desired.lambda_d - e_f * self.gains.k_f;
        let mut u = mass * q_e2t * ddr_pr + c1_term + gravity
            - frame.j.transpose() * r2
            - q_e2t * s * self.gains.k_d;
        if self.gains.k_n != 0.0 {
            // Not in the paper: damping along the wall normal (`Gains::k_n`).
            u -= frame.j.transpose() * self.normal_velocity * self.gains.k_n;
        }
        if self.gains.k_fd != 0.0 {
            // Not in the paper: normal damping from the rate of the filtered
            // force (`Gains::k_fd`); pressing harder pushes back.
            u += frame.j.transpose() * self.force_rate * self.gains.k_fd;
        }

        let mut history = self.history;
        history.rotate_right(1);
        history[0] = r_pr;
        let mut v = SVector::<f64, N>::zeros();
        let x = features(&self.wiring, &history, &frame.r_p, &dr_pr, &ddr_pr);
        if let Some(nn) = self.nn.as_ref() {
            v = nn.output(&x);
            if self.wiring.project_output {
                v = frame.motion_projector() * v;
            }
        }
        u += v;
        if u.iter().any(|x| !x.is_finite()) {
            return Err(ControlFault::NonFiniteTorque { t_s: meas.t_s });
        }
        // Anti-windup: a torque over the limit is clipped, and that sample
        // neither integrates the force error nor lets the NN learn (the
        // error it would learn from is the limit's, not the model's).
        let saturated = clip(&mut u, self.torque_limit_nm);
        if saturated {
            self.saturated_samples += 1;
        } else if let Some(nn) = self.nn.as_mut() {
            // The weights learn after the output used them, as before.
            nn.learn(&x, &(q_e2t * s));
        }

        self.e_f = if saturated { self.e_f } else { e_f };
        self.r_pr = r_pr;
        self.history = history;
        self.started = true;
        Ok(ControlOutput {
            u,
            v,
            r_p: frame.r_p,
            e_p,
            force_error,
            e_f,
            s,
            r_f: frame.r_f,
            phase: Phase::Contact,
        })
    }
}

/// Clips every joint of `u` to `[-limit_nm, limit_nm]`; whether any was
/// over. Real-time safe.
fn clip<const N: usize>(u: &mut SVector<f64, N>, limit_nm: f64) -> bool {
    let mut clipped = false;
    for x in u.iter_mut() {
        if x.abs() > limit_nm {
            *x = x.signum() * limit_nm;
            clipped = true;
        }
    }
    clipped
}

/// The most free task coordinates a law is built for: a 6-joint arm on a
/// plane (`P = N - 1`).
pub const MAX_TASK_COORDINATES: usize = 5;

// Every feature vector fits the network's input storage.
const _: () = assert!(MAX_TAPS * MAX_TASK_COORDINATES <= MAX_INPUTS);
const _: () = assert!(3 * MAX_TASK_COORDINATES <= MAX_INPUTS);

/// The NN input vector for the configured features; unused entries are zero.
fn features<const P: usize>(
    wiring: &NnWiring,
    history: &[SVector<f64, P>; MAX_TAPS],
    r_p: &SVector<f64, P>,
    dr_pr: &SVector<f64, P>,
    ddr_pr: &SVector<f64, P>,
) -> SVector<f64, MAX_INPUTS> {
    let mut x = SVector::<f64, MAX_INPUTS>::zeros();
    match wiring.input {
        NnInput::DelayLine => {
            // Oldest first, as the paper writes [r_pr(t-2), r_pr(t-1), r_pr(t)].
            for k in 0..wiring.taps {
                let sample = &history[wiring.taps - 1 - k];
                for i in 0..P {
                    x[k * P + i] = sample[i];
                }
            }
        }
        NnInput::ReferenceState => {
            for i in 0..P {
                x[i] = r_p[i];
                x[P + i] = dr_pr[i];
                x[2 * P + i] = ddr_pr[i];
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: the guard printed "|det [J; P]| = -0.0159", a signed
    /// value inside absolute-value bars.
    #[test]
    fn the_singularity_guard_prints_the_magnitude() {
        let text = ControlFault::NearSingular {
            det: -0.0159,
            limit: 0.02,
            t_s: 1.0,
        }
        .to_string();
        assert!(text.contains("|det [J; P]| = 0.0159"), "{text}");
        assert!(!text.contains("-0.0159"), "{text}");
    }
}
