//! `nncomp identify` for a URDF arm (`[robot] model = "urdf"`): its bodies'
//! inertial parameters from a motion on the surface.
//!
//! The dynamics are linear in the bodies' standard parameters `pi`
//! (`crate::model::regressor`): `Y(q, q', q'') pi = tau + J^T lambda` (eq. 1
//! with eq. 5's constraint force). Only the base parameters `theta_b = K pi`
//! are determined by any motion; the fit is of them, along the surface
//! ([`fit`]):
//!
//! ```text
//! P_t Y_b theta_b = P_t tau,     P_t = 1 - J^T J / |J|^2   (J = n^T J_v, eq. 5)
//! ```
//!
//! `P_t` removes the contact force, so, as for the five-bar, no model of
//! the contact is needed, and the measured force checks the fit through
//! `lambda = J (Y_b theta_b - tau) / |J|^2`.
//!
//! A motion on a surface with the tool's orientation bounded does not move
//! every base parameter: some combinations enter the torque too weakly to
//! be told apart. The fit is therefore made in the directions the motion
//! excites (eigenvalues of the column-scaled normal matrix within
//! `MAX_CONDITION^2` of the largest: a condition number of the regressor
//! within `MAX_CONDITION`), and the others are left to the next step. The
//! output says how much of each base parameter the motion excited.
//!
//! The controller needs whole bodies (`[controller.nominal_links]`), not
//! base parameters. The bodies written ([`lift()`]) meet the fitted
//! directions exactly and are the nominal ones moved, as little as the
//! alternating projections find, into physical bodies; any set with the
//! same `theta_b` gives the same torques at every state.
//!
//! ```text
//! motion   the multisine on every free coordinate, as waypoints
//! fit      the fit along the surface, its residuals and force check
//! lift     bodies from base parameters: physical, near the nominal model
//! ```

pub mod fit;
pub mod lift;
pub mod motion;

use std::sync::atomic::AtomicBool;

use serde_json::{json, Value};

pub use fit::{fit_arm, ArmFit, BaseEstimate};
pub use lift::lift;
pub use motion::ArmMotion;

use super::excitation::TORQUE_SHARE;
use super::fit::{FitSettings, Sample};
use super::{IdentifyError, IdentifyRequest, With, MAX_RESIDUAL, MIN_FORCE_N};
use crate::experiment::Config;
use crate::model::chain::ChainDescription;
use crate::model::constrained_arm::{ArmCase, ConstrainedArm};
use crate::model::regressor::STANDARD_NAMES;
use nncomp_core::arm_setup::{with_arm, ArmVisitor};

/// Why an arm's fit does not describe the device, if it does not.
pub fn verdict(fit: &ArmFit) -> Option<String> {
    if fit.force_rms_n < MIN_FORCE_N {
        return Some(format!(
            "the device read {:.3} N of contact force (RMS) while the controller pressed on the \
             surface: it is not this arm on this surface (or its force sensor is not connected)",
            fit.force_rms_n
        ));
    }
    if fit.residual_relative > MAX_RESIDUAL {
        return Some(format!(
            "the arm's rigid-body model leaves {:.1}% of the torque along the surface unexplained \
             (at most {:.0}%): the device is not this URDF's chain (joint friction, another \
             kinematics, flexible joints?)",
            100.0 * fit.residual_relative,
            100.0 * MAX_RESIDUAL
        ));
    }
    if let Some(k) = fit.links.iter().position(Option::is_none) {
        return Some(format!(
            "the body of `{}` came out with a mass that is not positive: the motion does not \
             separate it (widen --range-m or --range-rad), or the device is not this URDF's \
             chain (joint friction, other kinematics)",
            fit.joints[k]
        ));
    }
    if fit.indefinite > 0 {
        return Some(format!(
            "the fitted mass matrix is not positive definite at {} of {} recorded configurations: \
             no rigid body of this URDF's chain moves so, so the device is not that chain (joint \
             friction, other kinematics, flexible joints?); {:.1}% of the torque along the \
             surface is unexplained",
            fit.indefinite,
            fit.configurations,
            100.0 * fit.residual_relative
        ));
    }
    None
}

/// What `nncomp identify` found for an arm.
#[derive(Debug, Clone)]
pub struct ArmIdentified {
    /// The fit.
    pub fit: ArmFit,
    /// Why it is not to be used, if it is not.
    pub refused: Option<String>,
    /// Joint states recorded.
    pub states: usize,
    /// Samples in clean stretches.
    pub samples: usize,
    /// The nominal model's largest torque along the motion, N m.
    pub nominal_torque_nm: f64,
    /// The motion.
    pub motion: ArmMotion,
    /// What was left out of the fit.
    pub unusable: super::Unusable,
}

impl ArmIdentified {
    /// The `--json` object: `nominal_links` with exactly the
    /// `[controller.nominal_links]` tables, the base parameters beside.
    pub fn to_json(&self, req: &IdentifyRequest) -> Value {
        let f = &self.fit;
        let mut links = serde_json::Map::new();
        for (name, body) in f.joints.iter().zip(&f.links) {
            if let Some(b) = body {
                links.insert(
                    name.clone(),
                    json!({ "mass_kg": b.mass_kg, "com_m": b.com_m, "inertia_kg_m2": b.inertia_kg_m2 }),
                );
            }
        }
        let base: Vec<Value> = f
            .base
            .iter()
            .map(|b| {
                json!({
                    "name": b.name,
                    "value": b.value,
                    "nominal": b.nominal,
                    "standard_error": b.standard_error,
                    "excited": b.excited,
                })
            })
            .collect();
        json!({
            "instance": req.instance,
            "preset": req.preset,
            "robot": "urdf",
            "joints": f.joints,
            "accepted": self.refused.is_none(),
            "refused": self.refused,
            "nominal_links": links,
            "standard_parameters": f.standard,
            "standard_parameter_names": STANDARD_NAMES,
            "base_parameters": base,
            "base_count": f.base.len(),
            "excited": f.excited,
            "condition": f.condition,
            "residual_relative": f.residual_relative,
            "nominal_residual_relative": f.nominal_residual_relative,
            "force_residual_rms_n": f.force_residual_rms_n,
            "force_rms_n": f.force_rms_n,
            "unphysical_bodies": f.unphysical,
            "rows": f.rows,
            "range_rad": req.range_rad,
            "max_rate_rad_s": req.max_rate_rad_s,
            "frequencies_hz": self.motion.frequencies_hz(),
        })
        .with(super::run_facts(
            req,
            self.states,
            self.samples,
            &self.unusable,
            self.nominal_torque_nm,
        ))
    }

    /// The TOML snippet: every body as `[controller.nominal_links.<joint>]`.
    pub fn to_toml(&self, req: &IdentifyRequest) -> String {
        let f = &self.fit;
        let mut text = format!(
            "# nncomp identify --instance {} (preset {}): {} s on the surface, {} rows;\n\
             # {} of {} base parameters excited (condition number {:.1}), the rest kept at the\n\
             # nominal model's values; residual {:.2}% of the torque along the surface (the\n\
             # nominal model's: {:.2}%). The bodies replace the URDF's in the controller's model.\n",
            req.instance,
            req.preset,
            req.duration_s,
            f.rows,
            f.excited,
            f.base.len(),
            f.condition,
            100.0 * f.residual_relative,
            100.0 * f.nominal_residual_relative,
        );
        if !f.unphysical.is_empty() {
            text.push_str(&format!(
                "# Not physical bodies (an inertia about the centre of mass that no body has): {}.\n",
                f.unphysical.join(", ")
            ));
        }
        for (name, body) in f.joints.iter().zip(&f.links) {
            let Some(b) = body else { continue };
            let list = |v: &[f64]| {
                v.iter()
                    .map(|x| format!("{x:.9}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            text.push_str(&format!(
                "[controller.nominal_links.{name}]\nmass_kg = {:.9}\ncom_m = [{}]\ninertia_kg_m2 = [{}]\n",
                b.mass_kg,
                list(&b.com_m),
                list(&b.inertia_kg_m2)
            ));
        }
        text
    }

    /// One line for the terminal after the snippet.
    pub fn summary(&self) -> String {
        let f = &self.fit;
        format!(
            "# force check: predicted - measured {:.3} N RMS of {:.3} N; {} of {} base parameters excited",
            f.force_residual_rms_n,
            f.force_rms_n,
            f.excited,
            f.base.len()
        )
    }
}

/// Runs the identification of the URDF arm of `config` against the plant
/// of `req.instance`.
pub fn identify_arm(
    req: &IdentifyRequest,
    config: &Config,
    stop: &AtomicBool,
) -> Result<ArmIdentified, IdentifyError> {
    let setup = |e: String| IdentifyError::Setup(e);
    let run = |e: String| IdentifyError::Run(e);
    /// The arm's kind and its free coordinates.
    struct Shape;
    impl ArmVisitor for Shape {
        type Output = (ArmCase, usize);
        fn visit<const N: usize, const P: usize>(
            self,
            arm: ConstrainedArm<N, P>,
            _description: &ChainDescription,
        ) -> (ArmCase, usize) {
            (arm.case(), P)
        }
    }
    let ((case, free), joints) =
        with_arm(&config.robot, &config.surface, Shape).map_err(|e| setup(e.to_string()))?;
    let motion = ArmMotion::bounded(case, free, req);
    let (drive, csv) =
        super::write_motion(req, config, &motion.waypoints_csv(req.duration_s + 1.0))?;
    let mut walked = drive.clone();
    walked.trajectory.waypoints_csv = Some(csv.display().to_string());
    walked
        .trajectory
        .load_waypoints()
        .map_err(|e| run(e.to_string()))?;
    let preflight = crate::arm_loop::preflight_urdf(&walked).map_err(|e| {
        setup(format!(
            "{e} (the exciting motion, walked before it runs: narrow --range-m or --range-rad, \
             or lower --max-speed or --max-rate)"
        ))
    })?;
    let limit = config
        .plant
        .torque_limit_nm
        .min(config.controller.torque_limit_nm);
    let peak = preflight.walk.peak;
    if peak.torque_nm > TORQUE_SHARE * limit {
        return Err(setup(format!(
            "the nominal model needs {:.1} N m at joint {} (`{}`) at t = {:.3} s for this motion \
             and the {} N force, over {:.0}% of the torque limit {limit} N m; lower --max-speed, \
             --max-rate, --range-m or --range-rad",
            peak.torque_nm,
            peak.joint + 1,
            joints[peak.joint],
            peak.at_s,
            config.trajectory.force_n,
            100.0 * TORQUE_SHARE
        )));
    }
    let (states, commands) = super::drive(req, config, &drive, stop)?;
    let (segments, unusable) = super::segments(&states, &commands);
    let samples = segments.iter().map(Vec::len).sum();
    /// The fit on the arm at its joint count.
    struct Fitting<'a> {
        segments: &'a [Vec<Sample>],
        joints: &'a [String],
        settings: FitSettings,
        config: &'a Config,
    }
    impl ArmVisitor for Fitting<'_> {
        type Output = Result<ArmFit, String>;
        fn visit<const N: usize, const P: usize>(
            self,
            arm: ConstrainedArm<N, P>,
            description: &ChainDescription,
        ) -> Self::Output {
            let nominal = self
                .config
                .controller
                .nominal_chain(description)
                .map_err(|e| e.to_string())?;
            fit_arm(self.segments, &arm, &nominal, self.joints, &self.settings)
                .map_err(|e| e.to_string())
        }
    }
    let fitting = Fitting {
        segments: &segments,
        joints: &joints,
        settings: FitSettings {
            period_s: config.run.sample_period_s,
            cutoff_hz: req.cutoff_hz,
            margin: (0.5 / config.run.sample_period_s) as usize,
        },
        config,
    };
    let fit = with_arm(&config.robot, &config.surface, fitting)
        .map_err(|e| run(e.to_string()))?
        .0
        .map_err(|e| {
            run(format!(
                "{e}; of {} joint states: {}",
                states.len(),
                unusable.describe()
            ))
        })?;
    let refused = verdict(&fit);
    Ok(ArmIdentified {
        fit,
        refused,
        states: states.len(),
        samples,
        nominal_torque_nm: peak.torque_nm,
        motion,
        unusable,
    })
}
