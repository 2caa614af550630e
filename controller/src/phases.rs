//! Contact phases: approach the wall under position control, switch to the
//! paper's law (eqs. 24-28) without a jump in torque, notice a lost contact
//! and approach again (or stop). Off by default: the paper starts on the
//! wall and runs its law from the first sample.
//!
//! ```text
//!        pressing force >= contact_force_n             transfer_s over
//!  APPROACH ───────────────────────────▶ TRANSFER ─────────────────────▶ CONTACT
//!     ▲                                     │                               │
//!     │ pressing force < loss_force_n for loss_time_s (on_loss = "approach") │
//!     └─────────────────────────────────────┴───────────────────────────────┘
//!                                  (on_loss = "safe": RELEASED, the safe torque to the end)
//! ```
//!
//! The force the phases look at is the one the law uses: low-passed when
//! `[controller.filters] force_cutoff_hz` is set.
//!
//! **Which way is pressing.** `lambda` is the surface's force on the tool
//! along the surface's normal, positive when the tool presses into it, on
//! whichever side the surface faces (docs/CONTRACT.md "Units, clocks and
//! signs"), and `r_f = Phi` is the tool's distance to it along the same
//! normal. So pressing always means moving towards smaller `r_f`, and
//! every threshold below is on `lambda` itself. A contact force is
//! *commanded* while `lambda_d >= contact_force_n`; a smaller or negative
//! command (a profile at 0 N) asks for no contact, and the approach holds.
//!
//! **Approach** (not in the paper): a task-space PD with the nominal model,
//! `r = [r_f; r_p]`, gains from `Lambda1` (`k_p = lambda1^2`,
//! `k_v = 2 lambda1`, critically damped):
//!
//! ```text
//! r_f*'   = -v_a              (only while lambda_d >= contact_force_n: otherwise 0, it holds)
//! r_f*   += T r_f*'
//! a_f     = -k_v (r_f' - r_f*') - k_p (r_f - r_f*)
//! a_p     = r_pd'' - k_v (r_p' - r_pd') - k_p (r_p - r_pd)
//! u       = M^ (Q a + Q' r') + C^ q' + g^          (q'' = Q r'' + Q' r', eq. 11 differentiated)
//! ```
//!
//! The moving set-point `r_f*` walks into the wall at `v_a` (against the
//! surface's normal), so once the wall stops the end effector the push
//! grows at about `k_p m v_a` per second, whatever the wall's stiffness,
//! until the pressing force passes the threshold.
//!
//! **Transfer** (bumpless): at the switch the law starts afresh (its
//! integrators and reference; the NN keeps its weights), its force command
//! ramps from the force measured at the switch to `lambda_d` over
//! `transfer_s`, and the difference between the last approach torque and
//! the law's first torque is added to the law's torque and decays linearly
//! to zero over the same time, so that the commanded torque is continuous.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use nncomp_core::model::RobotDynamics;
use nncomp_core::task_space::TaskFrame;
use nncomp_core::trajectory::Desired;
use nncomp_core::wire::phase;

/// Where the controller is in making and keeping contact. Its wire value
/// is the telemetry payload's `phase` ([`nncomp_core::wire::phase`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Moving toward the wall (or holding off it) under position control.
    Approach,
    /// The paper's law, with the bumpless-transfer offset still decaying.
    Transfer,
    /// The paper's law, eqs. (24)-(28).
    Contact,
    /// Contact was lost with `on_loss = "safe"`: the safe torque to the end.
    Released,
}

impl Phase {
    /// The telemetry payload's value of the phase.
    pub fn wire(self) -> u32 {
        match self {
            Phase::Approach => phase::APPROACH,
            Phase::Transfer => phase::TRANSFER,
            Phase::Contact => phase::CONTACT,
            Phase::Released => phase::RELEASED,
        }
    }

    /// The phase of a telemetry code, `None` for a code that is none.
    pub fn from_wire(code: u32) -> Option<Self> {
        [
            Phase::Approach,
            Phase::Transfer,
            Phase::Contact,
            Phase::Released,
        ]
        .into_iter()
        .find(|p| p.wire() == code)
    }

    /// Whether the paper's law computes the torque in this phase.
    pub fn is_law(self) -> bool {
        matches!(self, Phase::Transfer | Phase::Contact)
    }
}

/// What the controller does when contact is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnContactLoss {
    /// Approach the wall again (default).
    #[default]
    Approach,
    /// Command the safe torque (a disabled command) to the end of the run.
    Safe,
}

/// The phases' settings, in samples where the configuration says seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSettings {
    /// Approach speed along the wall normal, m/s.
    pub approach_speed_m_s: f64,
    /// Filtered pressing force `lambda` that ends the approach, N; also the
    /// smallest `lambda_d` that counts as a contact force commanded.
    pub contact_force_n: f64,
    /// Samples of the bumpless transfer (0: the law takes over at once).
    pub transfer_samples: u32,
    /// Contact is lost when the filtered pressing force stays below this ...
    pub loss_force_n: f64,
    /// ... for this many samples.
    pub loss_samples: u32,
    /// What a lost contact leads to.
    pub on_loss: OnContactLoss,
    /// Largest travel of one approach's set-point before the controller
    /// gives up (no wall where one was expected), m.
    pub max_travel_m: f64,
}

/// A change of phase, for the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseChange {
    /// The phase left.
    pub from: Phase,
    /// The phase entered.
    pub to: Phase,
    /// Time of the sample, s.
    pub t_s: f64,
    /// The (filtered) force `lambda` that caused it, N.
    pub force_n: f64,
}

/// The phases' state between samples. Constant size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases<const N: usize, const M: usize> {
    settings: PhaseSettings,
    phase: Option<Phase>,
    set_point: SVector<f64, M>,
    travelled_m: f64,
    transfer_done: u32,
    offset: SVector<f64, N>,
    force_at_switch: SVector<f64, M>,
    below_for: u32,
    last_u: SVector<f64, N>,
    contacts_made: u32,
    contacts_lost: u32,
    change: Option<PhaseChange>,
    /// Time of the last sample decided, s.
    last_t_s: f64,
    /// Largest filtered pressing force seen (smallest component), N.
    pressing_peak_n: f64,
}

/// What the phases decide for one sample, before the torque is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Compute the approach torque.
    Approach,
    /// Run the law; `restart` says it starts afresh at this sample (a switch).
    Law {
        /// The law's integrators and reference start again.
        restart: bool,
    },
    /// Command the safe torque.
    Released,
}

impl<const N: usize, const M: usize> Phases<N, M> {
    /// Phases with `settings`, before the first sample.
    pub fn new(settings: PhaseSettings) -> Self {
        Self {
            settings,
            phase: None,
            set_point: SVector::zeros(),
            travelled_m: 0.0,
            transfer_done: 0,
            offset: SVector::zeros(),
            force_at_switch: SVector::zeros(),
            below_for: 0,
            last_u: SVector::zeros(),
            contacts_made: 0,
            contacts_lost: 0,
            change: None,
            last_t_s: 0.0,
            pressing_peak_n: f64::NEG_INFINITY,
        }
    }

    /// The current phase (`Approach` before the first sample).
    pub fn phase(&self) -> Phase {
        self.phase.unwrap_or(Phase::Approach)
    }

    /// Contacts made so far (the switches to the law, and a start on the wall).
    pub fn contacts_made(&self) -> u32 {
        self.contacts_made
    }

    /// Contacts lost so far.
    pub fn contacts_lost(&self) -> u32 {
        self.contacts_lost
    }

    /// The pressing force that ends an approach, N (`contact_force_n`).
    pub fn contact_force_n(&self) -> f64 {
        self.settings.contact_force_n
    }

    /// Time of the last sample decided, s (0 before the first).
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// The largest filtered pressing force `lambda` seen so far, N
    /// (of the constraint that pressed least; -inf before the first sample).
    pub fn pressing_peak_n(&self) -> f64 {
        self.pressing_peak_n
    }

    /// Whether a contact force is commanded on every constraint:
    /// `lambda_d >= contact_force_n`.
    fn commanded(&self, lambda_d: &SVector<f64, M>) -> bool {
        let c = self.settings.contact_force_n;
        lambda_d.iter().all(|l| *l >= c)
    }

    /// The change of phase of the last sample, taken (so each is reported once).
    pub fn take_change(&mut self) -> Option<PhaseChange> {
        self.change.take()
    }

    /// Back to before the first sample (the plant came back); the counts stay.
    pub fn restart(&mut self) {
        self.phase = None;
        self.below_for = 0;
        self.transfer_done = 0;
        self.offset = SVector::zeros();
        self.last_u = SVector::zeros();
    }

    fn enter(&mut self, to: Phase, t_s: f64, force: &SVector<f64, M>, r_f: &SVector<f64, M>) {
        let from = self.phase();
        let from_law = self.phase.is_some_and(Phase::is_law);
        if to == Phase::Approach {
            self.set_point = *r_f;
            self.travelled_m = 0.0;
        }
        if to.is_law() && !from_law {
            self.contacts_made += 1;
            self.below_for = 0;
            self.transfer_done = 0;
            self.force_at_switch = *force;
        }
        if self.phase.is_some() {
            self.change = Some(PhaseChange {
                from,
                to,
                t_s,
                force_n: force[0],
            });
        }
        self.phase = Some(to);
    }

    /// The phase of this sample from the (filtered) force: the switches
    /// of the module's diagram, on the pressing force `lambda`.
    /// `r_f` is the constraint value at the state, `lambda_d` the force
    /// commanded: an approach ends
    /// only while a contact force is commanded (with 0 N commanded the
    /// robot holds off the wall, and touching it is no reason to start the
    /// law).
    pub fn decide(
        &mut self,
        t_s: f64,
        force: &SVector<f64, M>,
        r_f: &SVector<f64, M>,
        lambda_d: &SVector<f64, M>,
    ) -> Decision {
        let s = self.settings;
        self.last_t_s = t_s;
        let pressing = force;
        self.pressing_peak_n = self.pressing_peak_n.max(pressing.min());
        let touching = pressing.iter().all(|f| *f >= s.contact_force_n);
        let commanded = self.commanded(lambda_d);
        match self.phase {
            None if touching && commanded => {
                // Started on the wall: the law from the first sample, as in
                // the paper (nothing to transfer from).
                self.enter(Phase::Contact, t_s, force, r_f);
                Decision::Law { restart: false }
            }
            None => {
                self.enter(Phase::Approach, t_s, force, r_f);
                Decision::Approach
            }
            Some(Phase::Approach) if touching && commanded => {
                let to = if s.transfer_samples > 0 {
                    Phase::Transfer
                } else {
                    Phase::Contact
                };
                self.enter(to, t_s, force, r_f);
                Decision::Law { restart: true }
            }
            Some(Phase::Approach) => Decision::Approach,
            Some(Phase::Released) => Decision::Released,
            Some(p @ (Phase::Transfer | Phase::Contact)) => {
                if pressing.iter().any(|f| *f < s.loss_force_n) {
                    self.below_for += 1;
                } else {
                    self.below_for = 0;
                }
                if self.below_for >= s.loss_samples {
                    self.contacts_lost += 1;
                    return match s.on_loss {
                        OnContactLoss::Approach => {
                            self.enter(Phase::Approach, t_s, force, r_f);
                            Decision::Approach
                        }
                        OnContactLoss::Safe => {
                            self.enter(Phase::Released, t_s, force, r_f);
                            Decision::Released
                        }
                    };
                }
                if p == Phase::Transfer && self.transfer_done >= s.transfer_samples {
                    self.enter(Phase::Contact, t_s, force, r_f);
                }
                Decision::Law { restart: false }
            }
        }
    }

    /// The force command the law tracks: during the transfer a ramp from
    /// the force at the switch to `lambda_d`, reaching it at the transfer's
    /// last sample; `lambda_d` itself otherwise.
    pub fn law_desired<const P: usize>(&self, desired: &Desired<P, M>) -> Desired<P, M> {
        if self.phase != Some(Phase::Transfer) {
            return *desired;
        }
        let alpha = f64::from(self.transfer_done + 1) / f64::from(self.settings.transfer_samples);
        let mut d = *desired;
        d.lambda_d = self.force_at_switch + (desired.lambda_d - self.force_at_switch) * alpha;
        d
    }

    /// The torque to command from the law's `u_law`: at the switch (`restart`)
    /// the offset to the last torque is taken; during the transfer it is
    /// added and decays linearly to zero at its last sample.
    pub fn law_torque(&mut self, u_law: &SVector<f64, N>, restart: bool) -> SVector<f64, N> {
        if restart && self.phase == Some(Phase::Transfer) {
            self.offset = self.last_u - u_law;
        }
        let u = if self.phase == Some(Phase::Transfer) {
            let n = f64::from(self.settings.transfer_samples);
            let left = 1.0 - f64::from(self.transfer_done) / n;
            self.transfer_done += 1;
            u_law + self.offset * left
        } else {
            *u_law
        };
        self.last_u = u;
        u
    }

    /// Notes the torque commanded in approach (the offset's reference at a
    /// switch).
    pub fn note_approach_torque(&mut self, u: &SVector<f64, N>) {
        self.last_u = *u;
    }

    /// Moves the approach set-point on by one sample into the surface
    /// (`r_f* -= v_a T`), when a contact force is
    /// commanded; `Err` with the travel when it went past `max_travel_m`.
    pub fn advance_set_point(
        &mut self,
        period_s: f64,
        lambda_d: &SVector<f64, M>,
    ) -> Result<SVector<f64, M>, f64> {
        let s = self.settings;
        if self.commanded(lambda_d) {
            let step = s.approach_speed_m_s * period_s;
            for x in self.set_point.iter_mut() {
                *x += -step;
            }
            self.travelled_m += step;
            if self.travelled_m > s.max_travel_m {
                return Err(self.travelled_m);
            }
        }
        Ok(self.set_point)
    }

    /// The set-point's velocity `r_f*'` this sample, m/s: `-v_a`
    /// while a contact force is commanded, 0 (it holds) otherwise.
    pub fn approach_velocity(&self, lambda_d: &SVector<f64, M>) -> SVector<f64, M> {
        if self.commanded(lambda_d) {
            SVector::repeat(-self.settings.approach_speed_m_s)
        } else {
            SVector::zeros()
        }
    }

    /// Whether the run may end as it is: `Err` with the time of the last
    /// sample and the largest pressing force seen when no contact was ever
    /// made (the phases are on and the law never ran).
    pub fn check_contact_made(&self) -> Result<(), (f64, f64)> {
        if self.contacts_made == 0 {
            Err((self.last_t_s, self.pressing_peak_n))
        } else {
            Ok(())
        }
    }
}

/// The approach torque of the module's doc: a critically damped task-space
/// PD on `[r_f; r_p]` through the nominal model (not in the paper), the
/// set-point `set_point` moving at `set_point_velocity` along `r_f`
/// (`q'' = Q r'' + Q' r'`, eq. 11 differentiated). Real-time safe.
#[allow(clippy::too_many_arguments)]
pub fn approach_torque<D: RobotDynamics<N>, const N: usize, const M: usize, const P: usize>(
    nominal: &D,
    frame: &TaskFrame<N, M, P>,
    q: &SVector<f64, N>,
    dq: &SVector<f64, N>,
    desired: &Desired<P, M>,
    set_point: &SVector<f64, M>,
    set_point_velocity: &SVector<f64, M>,
    lambda1: f64,
) -> SVector<f64, N> {
    let (k_p, k_v) = (lambda1 * lambda1, 2.0 * lambda1);
    let dr = frame.jq * dq;
    let mut a = SVector::<f64, N>::zeros();
    for i in 0..M {
        a[i] = -k_v * (dr[i] - set_point_velocity[i]) - k_p * (frame.r_f[i] - set_point[i]);
    }
    for i in 0..P {
        a[M + i] = desired.ddr_pd[i]
            - k_v * (dr[M + i] - desired.dr_pd[i])
            - k_p * (frame.r_p[i] - desired.r_pd[i]);
    }
    let ddq = frame.q_map * a + frame.q_map_dot * dr;
    let m: SMatrix<f64, N, N> = nominal.inertia_trig(q, &frame.trig);
    m * ddq + nominal.coriolis_trig(q, dq, &frame.trig) * dq + nominal.gravity(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    fn settings() -> PhaseSettings {
        PhaseSettings {
            approach_speed_m_s: 0.01,
            contact_force_n: 1.0,
            transfer_samples: 4,
            loss_force_n: 0.5,
            loss_samples: 3,
            on_loss: OnContactLoss::Approach,
            max_travel_m: 0.05,
        }
    }

    fn f(x: f64) -> Vector1<f64> {
        Vector1::new(x)
    }

    #[test]
    fn a_start_on_the_wall_runs_the_law_at_once() {
        let mut p = Phases::<2, 1>::new(settings());
        assert_eq!(
            p.decide(0.0, &f(2.0), &f(0.0), &f(10.0)),
            Decision::Law { restart: false }
        );
        assert_eq!(p.phase(), Phase::Contact);
        assert_eq!(p.contacts_made(), 1);
        assert!(p.take_change().is_none(), "the start is not a change");
    }

    #[test]
    fn approach_switches_at_the_threshold_and_the_transfer_ends_on_time() {
        let mut p = Phases::<2, 1>::new(settings());
        assert_eq!(
            p.decide(0.0, &f(0.0), &f(0.005), &f(10.0)),
            Decision::Approach
        );
        assert_eq!(
            p.decide(0.001, &f(0.99), &f(0.0), &f(10.0)),
            Decision::Approach
        );
        p.note_approach_torque(&Vector2::new(1.0, -1.0));
        assert_eq!(
            p.decide(0.002, &f(1.0), &f(0.0), &f(10.0)),
            Decision::Law { restart: true }
        );
        assert_eq!(p.phase(), Phase::Transfer);
        let change = p.take_change().expect("a change");
        assert_eq!((change.from, change.to), (Phase::Approach, Phase::Transfer));
        // The first law torque is replaced by the last approach torque...
        let u_law = Vector2::new(3.0, 5.0);
        assert_eq!(p.law_torque(&u_law, true), Vector2::new(1.0, -1.0));
        // ... and the offset decays linearly over the 4 transfer samples.
        let mut steps = Vec::new();
        for k in 1..6 {
            assert_eq!(
                p.decide(0.002 + k as f64 * 1e-3, &f(5.0), &f(0.0), &f(10.0)),
                Decision::Law { restart: false }
            );
            steps.push(p.law_torque(&u_law, false));
        }
        assert_eq!(steps[0], Vector2::new(1.5, 0.5));
        assert_eq!(steps[2], Vector2::new(2.5, 3.5));
        assert_eq!(steps[3], u_law, "the transfer is over");
        assert_eq!(p.phase(), Phase::Contact);
        assert_eq!(
            p.contacts_made(),
            1,
            "the end of the transfer is not a new contact"
        );
    }

    #[test]
    fn the_force_command_ramps_from_the_switch_force() {
        let mut p = Phases::<2, 1>::new(settings());
        p.decide(0.0, &f(0.0), &f(0.005), &f(10.0));
        p.decide(0.001, &f(2.0), &f(0.0), &f(10.0));
        let d = Desired {
            r_pd: f(0.3),
            dr_pd: f(0.0),
            ddr_pd: f(0.0),
            lambda_d: f(10.0),
        };
        assert_eq!(p.law_desired(&d).lambda_d[0], 2.0 + 8.0 * 0.25);
        p.law_torque(&Vector2::zeros(), true);
        assert_eq!(p.law_desired(&d).lambda_d[0], 2.0 + 8.0 * 0.5);
    }

    #[test]
    fn contact_is_lost_after_the_loss_time_and_approached_again() {
        let mut p = Phases::<2, 1>::new(settings());
        p.decide(0.0, &f(5.0), &f(0.0), &f(10.0));
        for k in 0..2 {
            assert!(matches!(
                p.decide(k as f64, &f(0.1), &f(0.0), &f(10.0)),
                Decision::Law { .. }
            ));
        }
        // A sample above the threshold resets the count.
        p.decide(3.0, &f(0.6), &f(0.0), &f(10.0));
        p.decide(4.0, &f(0.1), &f(0.0), &f(10.0));
        p.decide(5.0, &f(0.1), &f(0.0), &f(10.0));
        assert_eq!(
            p.decide(6.0, &f(0.1), &f(0.001), &f(10.0)),
            Decision::Approach
        );
        assert_eq!(p.contacts_lost(), 1);
        let change = p.take_change().expect("a change");
        assert_eq!(
            (change.from, change.to, change.t_s),
            (Phase::Contact, Phase::Approach, 6.0)
        );
    }

    #[test]
    fn with_on_loss_safe_a_lost_contact_releases_for_good() {
        let mut p = Phases::<2, 1>::new(PhaseSettings {
            on_loss: OnContactLoss::Safe,
            ..settings()
        });
        p.decide(0.0, &f(5.0), &f(0.0), &f(10.0));
        for k in 0..3 {
            p.decide(k as f64, &f(0.0), &f(0.0), &f(10.0));
        }
        assert_eq!(p.phase(), Phase::Released);
        assert_eq!(
            p.decide(9.0, &f(20.0), &f(0.0), &f(10.0)),
            Decision::Released
        );
    }

    #[test]
    fn with_no_force_commanded_touching_the_wall_does_not_start_the_law() {
        let mut p = Phases::<2, 1>::new(settings());
        assert_eq!(p.decide(0.0, &f(3.0), &f(0.0), &f(0.0)), Decision::Approach);
        assert_eq!(
            p.decide(0.001, &f(3.0), &f(0.0), &f(0.0)),
            Decision::Approach
        );
        assert_eq!(
            p.decide(0.002, &f(3.0), &f(0.0), &f(10.0)),
            Decision::Law { restart: true }
        );
    }

    #[test]
    fn the_set_point_moves_only_while_a_contact_force_is_commanded() {
        let mut p = Phases::<2, 1>::new(settings());
        p.decide(0.0, &f(0.0), &f(0.005), &f(10.0));
        let sp = p.advance_set_point(0.001, &f(0.0)).unwrap();
        assert_eq!(sp[0], 0.005, "no force commanded: it holds");
        assert_eq!(p.approach_velocity(&f(0.0))[0], 0.0);
        let sp = p.advance_set_point(0.001, &f(10.0)).unwrap();
        assert!((sp[0] - (0.005 - 1e-5)).abs() < 1e-15);
        assert_eq!(p.approach_velocity(&f(10.0))[0], -0.01, "into the surface");
        let mut last = Ok(sp);
        for _ in 0..6000 {
            last = p.advance_set_point(0.001, &f(10.0));
            if last.is_err() {
                break;
            }
        }
        assert!(
            last.is_err(),
            "no wall within max_travel_m: the approach gives up"
        );
    }

    #[test]
    fn a_negative_force_command_asks_for_no_contact_whichever_way_the_surface_faces() {
        // lambda > 0 presses on every side (docs/CONTRACT.md): -10 N is a
        // pull no surface can give, so the approach holds where it is.
        let mut p = Phases::<2, 1>::new(settings());
        assert_eq!(
            p.decide(0.0, &f(0.0), &f(0.005), &f(-10.0)),
            Decision::Approach
        );
        let sp = p.advance_set_point(0.001, &f(-10.0)).unwrap();
        assert_eq!(sp[0], 0.005, "it holds");
        assert_eq!(p.approach_velocity(&f(-10.0))[0], 0.0);
        // Touching with a negative command starts no law.
        assert_eq!(
            p.decide(0.001, &f(5.0), &f(0.0), &f(-10.0)),
            Decision::Approach
        );
        assert_eq!(p.contacts_made(), 0);
        // A pressing command then does, on the same force.
        assert_eq!(
            p.decide(0.002, &f(5.0), &f(0.0), &f(10.0)),
            Decision::Law { restart: true }
        );
    }

    #[test]
    fn a_force_that_turns_negative_in_contact_is_a_lost_contact() {
        let mut p = Phases::<2, 1>::new(settings());
        p.decide(0.0, &f(5.0), &f(0.0), &f(10.0));
        assert_eq!(p.phase(), Phase::Contact, "started on the wall, pressing");
        for k in 1..3 {
            p.decide(k as f64, &f(-3.0), &f(0.0), &f(10.0));
        }
        assert_eq!(p.phase(), Phase::Contact, "not lost before the loss time");
        p.decide(3.0, &f(-3.0), &f(0.0), &f(10.0));
        assert_eq!(p.phase(), Phase::Approach);
        assert_eq!(p.contacts_lost(), 1);
    }

    #[test]
    fn a_run_that_never_made_contact_is_refused_at_its_end() {
        let mut p = Phases::<2, 1>::new(settings());
        for k in 0..5 {
            p.decide(k as f64 * 1e-3, &f(0.3), &f(0.004), &f(10.0));
        }
        assert_eq!(p.check_contact_made(), Err((4.0 * 1e-3, 0.3)));
        p.decide(0.005, &f(1.5), &f(0.0), &f(10.0));
        assert_eq!(p.check_contact_made(), Ok(()));
    }
}
