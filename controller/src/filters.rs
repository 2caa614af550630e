//! What the controller does to its measurements before the law and to its
//! torque after it (`[controller.filters]`, `controller.torque_rate_limit_nm_per_s`),
//! all off by default, which leaves the law exactly the paper's.
//!
//! ```text
//! low-pass:    y_k = y_k-1 + a (x_k - y_k-1),   a = T / (T + 1 / (2 pi f_c))   (libfranka's gain)
//! rate limit:  u_k = u_k-1 + clamp(u_law - u_k-1, -R T, R T)                      per joint
//! ```
//!
//! The first sample passes unfiltered (`y_0 = x_0`, `u_0 = u_law`). While
//! the rate limit holds the torque back, or the plant reports it clipped
//! (`TORQUE_SATURATED`), the law's force integral `e_f` of eq. (25) is held
//! (anti-windup), so that it does not wind up against a torque that cannot
//! follow.

use nalgebra::SVector;

/// The gain `a` of a first-order low-pass with cutoff `cutoff_hz` sampled
/// every `period_s`; `None` for a cutoff of 0 (off).
pub fn low_pass_gain(cutoff_hz: f64, period_s: f64) -> Option<f64> {
    (cutoff_hz > 0.0).then(|| period_s / (period_s + 1.0 / (std::f64::consts::TAU * cutoff_hz)))
}

/// A first-order low-pass of a fixed-size vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass<const K: usize> {
    gain: f64,
    state: Option<SVector<f64, K>>,
}

impl<const K: usize> LowPass<K> {
    /// A filter with gain `gain` in (0, 1].
    pub fn new(gain: f64) -> Self {
        Self { gain, state: None }
    }

    /// Filters one sample. Real-time safe.
    #[inline]
    pub fn apply(&mut self, x: &SVector<f64, K>) -> SVector<f64, K> {
        let y = match self.state {
            Some(y) => y + (x - y) * self.gain,
            None => *x,
        };
        self.state = Some(y);
        y
    }

    /// Forgets the past (the next sample passes unfiltered).
    pub fn reset(&mut self) {
        self.state = None;
    }
}

/// A per-joint limit on how fast the torque may change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit<const N: usize> {
    max_step_nm: f64,
    last: Option<SVector<f64, N>>,
}

impl<const N: usize> RateLimit<N> {
    /// At most `rate_nm_per_s` per joint, sampled every `period_s`.
    pub fn new(rate_nm_per_s: f64, period_s: f64) -> Self {
        Self {
            max_step_nm: rate_nm_per_s * period_s,
            last: None,
        }
    }

    /// The torque to send for the law's `u`, and whether the limit held it
    /// back. Real-time safe.
    #[inline]
    pub fn apply(&mut self, u: &SVector<f64, N>) -> (SVector<f64, N>, bool) {
        let out = match self.last {
            None => *u,
            Some(last) => {
                let step = self.max_step_nm;
                last + (u - last).map(|d| d.clamp(-step, step))
            }
        };
        self.last = Some(out);
        (out, out != *u)
    }

    /// Forgets the last torque.
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// The rate of change of a signal, differenced over one sample:
/// `r_k = (x_k - x_k-1) / T`; the first sample gives 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate<const K: usize> {
    period_s: f64,
    last: Option<SVector<f64, K>>,
}

impl<const K: usize> Rate<K> {
    /// Differences every `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            last: None,
        }
    }

    /// The rate at this sample of `x`, per second. Real-time safe.
    #[inline]
    pub fn apply(&mut self, x: &SVector<f64, K>) -> SVector<f64, K> {
        let rate = match self.last {
            Some(last) => (x - last) / self.period_s,
            None => SVector::zeros(),
        };
        self.last = Some(*x);
        rate
    }

    /// Forgets the last sample (the next rate is 0).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// The measurement filters and the torque-rate limit of one law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaping<const N: usize, const M: usize> {
    /// Low-pass of the measured contact force.
    pub force: Option<LowPass<M>>,
    /// Low-pass of the measured joint velocity.
    pub velocity: Option<LowPass<N>>,
    /// Torque-rate limit.
    pub rate: Option<RateLimit<N>>,
    /// Rate of the contact force after its low-pass, for the normal
    /// damping taken from the force (`controller.k_fd`).
    pub force_rate: Option<Rate<M>>,
    /// Low-pass of the normal velocity `J q'` (after the velocity's own)
    /// for the normal damping `k_n`.
    pub normal_velocity: Option<LowPass<M>>,
}

impl<const N: usize, const M: usize> Shaping<N, M> {
    /// Nothing filtered, nothing limited: the paper's law.
    pub const NONE: Self = Self {
        force: None,
        velocity: None,
        rate: None,
        force_rate: None,
        normal_velocity: None,
    };

    /// Whether anything is on.
    pub fn is_on(&self) -> bool {
        self.force.is_some()
            || self.velocity.is_some()
            || self.rate.is_some()
            || self.force_rate.is_some()
            || self.normal_velocity.is_some()
    }

    /// Forgets every filter's and the limit's past.
    pub fn reset(&mut self) {
        if let Some(f) = self.force.as_mut() {
            f.reset();
        }
        if let Some(f) = self.velocity.as_mut() {
            f.reset();
        }
        if let Some(r) = self.rate.as_mut() {
            r.reset();
        }
        if let Some(r) = self.force_rate.as_mut() {
            r.reset();
        }
        if let Some(f) = self.normal_velocity.as_mut() {
            f.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Vector1, Vector2};

    use super::*;

    #[test]
    fn the_low_pass_step_response_is_one_minus_one_minus_a_to_the_k() {
        let a = low_pass_gain(100.0, 0.001).expect("on");
        assert!((a - 0.001 / (0.001 + 1.0 / (std::f64::consts::TAU * 100.0))).abs() < 1e-15);
        let mut f = LowPass::<1>::new(a);
        assert_eq!(
            f.apply(&Vector1::new(0.0))[0],
            0.0,
            "the first sample passes"
        );
        for k in 1..=50 {
            let y = f.apply(&Vector1::new(1.0))[0];
            let expected = 1.0 - (1.0 - a).powi(k);
            assert!((y - expected).abs() < 1e-12, "step {k}: {y} vs {expected}");
        }
        assert_eq!(low_pass_gain(0.0, 0.001), None);
    }

    #[test]
    fn the_rate_limit_bounds_every_step_and_says_when_it_bites() {
        let mut r = RateLimit::<2>::new(1000.0, 0.001);
        let (u0, held) = r.apply(&Vector2::new(5.0, -5.0));
        assert_eq!(
            (u0, held),
            (Vector2::new(5.0, -5.0), false),
            "the first passes"
        );
        let (u1, held) = r.apply(&Vector2::new(10.0, -5.5));
        assert!(held);
        assert_eq!(u1, Vector2::new(6.0, -5.5));
        let (u2, held) = r.apply(&Vector2::new(6.5, -5.5));
        assert!(!held);
        assert_eq!(u2, Vector2::new(6.5, -5.5));
    }

    #[test]
    fn the_rate_is_the_last_step_over_the_period_and_starts_at_zero() {
        let mut r = Rate::<1>::new(0.001);
        assert_eq!(r.apply(&Vector1::new(10.0))[0], 0.0, "no past yet");
        let first = r.apply(&Vector1::new(10.5))[0];
        assert!((first - 500.0).abs() < 1e-9, "{first}");
        let second = r.apply(&Vector1::new(10.25))[0];
        assert!((second + 250.0).abs() < 1e-9, "{second}");
        r.reset();
        assert_eq!(r.apply(&Vector1::new(3.0))[0], 0.0, "forgotten");
    }
}
