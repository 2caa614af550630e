//! Plausibility of the measurements the controller is given: a joint state
//! whose position is off the wall, whose joints move implausibly fast, or
//! whose time runs backwards is not used (docs/SAFETY.md). A pure check,
//! so that the rules can be tested without a plant; the loop decides what
//! a rejection does.

use std::fmt;

/// The configured bounds (`[controller]`); 0 turns a bound off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Largest `|Phi(q)|` accepted, m (`controller.max_constraint_error_m`).
    pub max_constraint_error_m: f64,
    /// Largest `|q_i'|` accepted, rad/s (`controller.max_joint_velocity_rad_s`).
    pub max_joint_velocity_rad_s: f64,
}

/// Why a state was not plausible, with the values that decided it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Implausible {
    /// The position is off the constraint: `|Phi(q)|` over the bound.
    OffConstraint {
        /// `|Phi(q)|`, m.
        error_m: f64,
        /// The bound, m.
        limit_m: f64,
    },
    /// A joint velocity over the bound.
    TooFast {
        /// The largest `|q_i'|`, rad/s.
        velocity_rad_s: f64,
        /// The bound, rad/s.
        limit_rad_s: f64,
    },
    /// The state's time is before the previous state's.
    TimeBackwards {
        /// This state's `time_s`.
        time_s: f64,
        /// The previous state's `time_s`.
        previous_s: f64,
    },
}

impl fmt::Display for Implausible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::OffConstraint { error_m, limit_m } => write!(
                f,
                "the position is {error_m:.4} m off the wall (controller.max_constraint_error_m = {limit_m})"
            ),
            Self::TooFast {
                velocity_rad_s,
                limit_rad_s,
            } => write!(
                f,
                "a joint moves at {velocity_rad_s:.3} rad/s (controller.max_joint_velocity_rad_s = {limit_rad_s})"
            ),
            Self::TimeBackwards { time_s, previous_s } => write!(
                f,
                "the state's time {time_s} s is before the previous state's {previous_s} s"
            ),
        }
    }
}

impl Plausibility {
    /// Checks one state: `constraint_error_m` is its `|Phi(q)|`,
    /// `dq_rad_s` its velocities, `time_s` its time, `previous_s` the time
    /// of the last state used (if any). A state with a NaN or infinite
    /// number passes here: the law refuses it and the run stops at once
    /// (a non-finite measurement is a fault, not a glitch). Real-time safe.
    pub fn check(
        &self,
        constraint_error_m: f64,
        dq_rad_s: &[f64],
        time_s: f64,
        previous_s: Option<f64>,
    ) -> Option<Implausible> {
        let finite = constraint_error_m.is_finite()
            && dq_rad_s.iter().all(|x| x.is_finite())
            && time_s.is_finite();
        if !finite {
            return None;
        }
        let limit_m = self.max_constraint_error_m;
        if limit_m > 0.0 && constraint_error_m > limit_m {
            return Some(Implausible::OffConstraint {
                error_m: constraint_error_m,
                limit_m,
            });
        }
        let velocity_rad_s = dq_rad_s.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let limit_rad_s = self.max_joint_velocity_rad_s;
        if limit_rad_s > 0.0 && velocity_rad_s > limit_rad_s {
            return Some(Implausible::TooFast {
                velocity_rad_s,
                limit_rad_s,
            });
        }
        match previous_s {
            Some(previous_s) if time_s < previous_s => {
                Some(Implausible::TimeBackwards { time_s, previous_s })
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOUNDS: Plausibility = Plausibility {
        max_constraint_error_m: 0.001,
        max_joint_velocity_rad_s: 20.0,
    };

    #[test]
    fn each_rule_rejects_with_its_values() {
        assert_eq!(BOUNDS.check(1e-15, &[0.5, -0.5], 1.0, Some(0.999)), None);
        assert_eq!(
            BOUNDS.check(0.01, &[0.0; 2], 1.0, None),
            Some(Implausible::OffConstraint {
                error_m: 0.01,
                limit_m: 0.001
            })
        );
        assert_eq!(
            BOUNDS.check(0.0, &[1.0, -25.0], 1.0, None),
            Some(Implausible::TooFast {
                velocity_rad_s: 25.0,
                limit_rad_s: 20.0
            })
        );
        assert_eq!(
            BOUNDS.check(0.0, &[0.0; 2], 0.5, Some(0.6)),
            Some(Implausible::TimeBackwards {
                time_s: 0.5,
                previous_s: 0.6
            })
        );
        // The same time again (a republication) is not backwards.
        assert_eq!(BOUNDS.check(0.0, &[0.0; 2], 0.6, Some(0.6)), None);
    }

    #[test]
    fn a_non_finite_state_is_left_to_the_law_which_stops_at_once() {
        assert_eq!(BOUNDS.check(0.0, &[0.0, f64::INFINITY], 1.0, None), None);
        assert_eq!(BOUNDS.check(f64::NAN, &[0.0; 2], 1.0, None), None);
    }

    #[test]
    fn a_zero_bound_is_off() {
        let off = Plausibility {
            max_constraint_error_m: 0.0,
            max_joint_velocity_rad_s: 0.0,
        };
        assert_eq!(off.check(1.0, &[100.0, 0.0], 1.0, None), None);
    }

    #[test]
    fn the_message_names_the_key_and_the_value() {
        let text = Implausible::OffConstraint {
            error_m: 0.0102,
            limit_m: 0.001,
        }
        .to_string();
        assert!(
            text.contains("0.0102") && text.contains("controller.max_constraint_error_m"),
            "{text}"
        );
    }
}
