//! Plausibility of the measurements the controller is given: a joint state
//! whose position is off the wall, whose joints move implausibly fast, or
//! whose time runs backwards is not used (docs/SAFETY.md). A pure check,
//! so that the rules can be tested without a plant; the loop decides what
//! a rejection does.
//!
//! **The limit follows the wall.** On the rigid wall the tool is on the
//! plane up to round-off, and `|Phi(q)| <= max_constraint_error_m` (1 mm)
//! is the whole rule. A compliant wall is entered: at a force `F` a wall of
//! stiffness `k` (Hunt-Crossley exponent `n`) is `d = (F / k)^(1/n)` deep,
//! 1 mm at 10 N and 1e4 N/m. Then the two sides of the plane get their own
//! limits: off the wall (`Phi > 0`) still `max_constraint_error_m`, into
//! it (`Phi < 0`) a [`PenetrationLimit`]: derived from `[plant.contact]`
//! as [`PenetrationLimit::derived`] (`3 d + 1 mm` at the largest commanded
//! force), or `controller.max_penetration_m` when set, the key for a
//! third-party plant whose wall `[plant.contact]` does not describe (a
//! MuJoCo contact's depth depends on its solver parameters and on the
//! sliding speed). A rejection names the limit that refused the state.

use std::fmt;

/// The configured bounds (`[controller]`); 0 turns a bound off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Largest `|Phi(q)|` accepted, m (`controller.max_constraint_error_m`);
    /// with a [`Self::penetration`] limit only on the side off the wall.
    pub max_constraint_error_m: f64,
    /// Largest `|q_i'|` accepted, rad/s (`controller.max_joint_velocity_rad_s`).
    pub max_joint_velocity_rad_s: f64,
    /// Largest depth into the wall (`-Phi(q)`) accepted on a wall that is
    /// entered; `None`: a rigid wall, `|Phi|` against the constraint bound.
    pub penetration: Option<PenetrationLimit>,
}

/// Margin of a derived penetration limit over its depth factor, m: the
/// rigid wall's default bound, for what the kinematics and the encoders
/// add to the depth.
pub const PENETRATION_MARGIN_M: f64 = 0.001;

/// Depth factor of a derived penetration limit: impacts and the force
/// loop's overshoot press harder than the commanded force (the robust
/// presets' peaks reach 1.4x it, a 1e6 N/m wall's 3.5x).
pub const PENETRATION_FACTOR: f64 = 3.0;

/// How deep into a wall a state may be, and where that number came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PenetrationLimit {
    /// The limit, m.
    pub limit_m: f64,
    /// Its source.
    pub source: PenetrationSource,
}

/// Where a [`PenetrationLimit`] came from, for the rejection's message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PenetrationSource {
    /// `PENETRATION_FACTOR (force_n / stiffness)^(1/exponent) + PENETRATION_MARGIN_M`
    /// from `[plant.contact]` and the largest commanded force.
    Derived {
        /// `plant.contact.stiffness_n_per_m`, N/m^n.
        stiffness_n_per_m: f64,
        /// `plant.contact.exponent` (1 for Kelvin-Voigt).
        exponent: f64,
        /// The largest force the trajectory commands, N.
        force_n: f64,
        /// The expected depth at that force, m.
        expected_m: f64,
    },
    /// `controller.max_penetration_m`, set.
    Configured,
}

impl PenetrationLimit {
    /// The limit of a compliant wall of `stiffness_n_per_m` and Hunt-Crossley
    /// `exponent` (1: Kelvin-Voigt) pressed with at most `force_n`:
    ///
    /// ```text
    /// d_expected = (F_max / k)^(1/n)                       (the static depth, docs/REALISM.md)
    /// limit      = PENETRATION_FACTOR d_expected + PENETRATION_MARGIN_M
    /// ```
    ///
    /// A non-positive force gives the margin alone.
    pub fn derived(stiffness_n_per_m: f64, exponent: f64, force_n: f64) -> Self {
        let expected_m = if force_n > 0.0 {
            (force_n / stiffness_n_per_m).powf(1.0 / exponent)
        } else {
            0.0
        };
        Self {
            limit_m: PENETRATION_FACTOR * expected_m + PENETRATION_MARGIN_M,
            source: PenetrationSource::Derived {
                stiffness_n_per_m,
                exponent,
                force_n,
                expected_m,
            },
        }
    }

    /// `controller.max_penetration_m = limit_m`.
    pub fn configured(limit_m: f64) -> Self {
        Self {
            limit_m,
            source: PenetrationSource::Configured,
        }
    }
}

impl fmt::Display for PenetrationLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.source {
            PenetrationSource::Derived {
                stiffness_n_per_m,
                exponent,
                force_n,
                expected_m,
            } => write!(
                f,
                "the penetration limit {:.4} m derived from [plant.contact]: {expected_m:.6} m expected at the largest commanded {force_n} N on stiffness_n_per_m = {stiffness_n_per_m:e}, exponent {exponent}, times {PENETRATION_FACTOR} plus {PENETRATION_MARGIN_M} m; a plant whose wall [plant.contact] does not describe (a third-party bridge) sets controller.max_penetration_m",
                self.limit_m
            ),
            PenetrationSource::Configured => {
                write!(f, "controller.max_penetration_m = {}", self.limit_m)
            }
        }
    }
}

/// Why a state was not plausible, with the values that decided it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Implausible {
    /// The position is off the constraint: `|Phi(q)|` over the bound (on
    /// a wall that is entered: off it, on the tool's side).
    OffConstraint {
        /// `|Phi(q)|`, m.
        error_m: f64,
        /// The bound, m.
        limit_m: f64,
    },
    /// The position is deeper into a wall than its penetration limit.
    TooDeep {
        /// `-Phi(q)`, m.
        depth_m: f64,
        /// The limit and its source.
        limit: PenetrationLimit,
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
            Self::TooDeep { depth_m, limit } => {
                write!(f, "the position is {depth_m:.4} m into the wall, past {limit}")
            }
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
    /// Checks one state: `phi_m` is its signed `Phi(q)` (negative into
    /// the wall), `dq_rad_s` its velocities, `time_s` its time,
    /// `previous_s` the time of the last state used (if any). A state with
    /// a NaN or infinite number passes here: the law refuses it and the run
    /// stops at once (a non-finite measurement is a fault, not a glitch).
    /// Real-time safe.
    pub fn check(
        &self,
        phi_m: f64,
        dq_rad_s: &[f64],
        time_s: f64,
        previous_s: Option<f64>,
    ) -> Option<Implausible> {
        let finite =
            phi_m.is_finite() && dq_rad_s.iter().all(|x| x.is_finite()) && time_s.is_finite();
        if !finite {
            return None;
        }
        let limit_m = self.max_constraint_error_m;
        match self.penetration {
            Some(limit) if phi_m < 0.0 => {
                if limit.limit_m > 0.0 && -phi_m > limit.limit_m {
                    return Some(Implausible::TooDeep {
                        depth_m: -phi_m,
                        limit,
                    });
                }
            }
            _ => {
                if limit_m > 0.0 && phi_m.abs() > limit_m {
                    return Some(Implausible::OffConstraint {
                        error_m: phi_m.abs(),
                        limit_m,
                    });
                }
            }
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
        penetration: None,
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
            penetration: None,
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

    #[test]
    fn the_rigid_wall_bounds_both_sides_alike() {
        assert!(BOUNDS.check(-0.0009, &[0.0; 2], 1.0, None).is_none());
        assert_eq!(
            BOUNDS.check(-0.0011, &[0.0; 2], 1.0, None),
            Some(Implausible::OffConstraint {
                error_m: 0.0011,
                limit_m: 0.001
            })
        );
    }

    #[test]
    fn a_derived_limit_is_three_expected_depths_plus_the_margin() {
        // 10 N on 1e4 N/m: 1 mm deep, so 3 mm + 1 mm.
        let l = PenetrationLimit::derived(1e4, 1.0, 10.0);
        assert!((l.limit_m - 0.004).abs() < 1e-12, "{l:?}");
        // Hertz's exponent: (10 / 1e6)^(1/1.5) = 4.64e-4 m.
        let h = PenetrationLimit::derived(1e6, 1.5, 10.0);
        let expected = (10.0_f64 / 1e6).powf(1.0 / 1.5);
        assert!((h.limit_m - (3.0 * expected + 0.001)).abs() < 1e-12);
        // Nothing pressed: the margin alone.
        assert_eq!(PenetrationLimit::derived(1e5, 1.0, 0.0).limit_m, 0.001);
    }

    #[test]
    fn a_compliant_wall_takes_its_depth_and_keeps_the_bound_off_it() {
        let wall = Plausibility {
            max_constraint_error_m: 0.001,
            max_joint_velocity_rad_s: 20.0,
            penetration: Some(PenetrationLimit::derived(1e4, 1.0, 10.0)),
        };
        // 1.5 mm in, which the rigid wall's 1 mm refuses: accepted here.
        assert!(BOUNDS.check(-0.0015, &[0.0; 2], 1.0, None).is_some());
        assert_eq!(wall.check(-0.0015, &[0.0; 2], 1.0, None), None);
        // Past 4 mm: too deep, naming the derived limit.
        let why = wall.check(-0.0041, &[0.0; 2], 1.0, None).expect("too deep");
        assert!(matches!(why, Implausible::TooDeep { depth_m, .. } if depth_m == 0.0041));
        let text = why.to_string();
        assert!(
            text.contains("0.0041 m into the wall")
                && text.contains("derived from [plant.contact]")
                && text.contains("controller.max_penetration_m"),
            "{text}"
        );
        // Off the wall the constraint bound holds as before.
        assert!(matches!(
            wall.check(0.0015, &[0.0; 2], 1.0, None),
            Some(Implausible::OffConstraint { .. })
        ));
    }

    #[test]
    fn a_configured_limit_says_it_was_set() {
        let wall = Plausibility {
            max_constraint_error_m: 0.001,
            max_joint_velocity_rad_s: 20.0,
            penetration: Some(PenetrationLimit::configured(0.005)),
        };
        assert_eq!(wall.check(-0.0049, &[0.0; 2], 1.0, None), None);
        let text = wall
            .check(-0.0051, &[0.0; 2], 1.0, None)
            .expect("too deep")
            .to_string();
        assert!(
            text.contains("controller.max_penetration_m = 0.005"),
            "{text}"
        );
        assert!(!text.contains("derived"), "{text}");
    }
}
