//! `nncomp identify` for a URDF arm (`[robot] model = "urdf"`): its bodies'
//! inertial parameters from a motion on the surface.
//!
//! The dynamics are linear in the bodies' standard parameters `pi`
//! (`crate::model::regressor`): `Y(q, q', q'') pi = tau + J^T lambda` (eq. 1
//! with eq. 5's constraint force). Only the base parameters `theta_b = K pi`
//! are determined by any motion; the fit is of them, along the surface:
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
//! [`MAX_CONDITION`] of the largest), and the others keep the nominal
//! model's values (`[controller] nominal_inertia_scale` times the URDF's):
//! what the motion cannot see, it leaves alone. The output says which
//! base parameters were identified and which were kept.
//!
//! The controller needs whole bodies (`[controller.nominal_links]`), not
//! base parameters. The bodies written are the nominal ones changed by the
//! least relative amount that gives the fitted base parameters
//! ([`lift`]); any other set with the same `theta_b` gives the same
//! torques at every state.

use std::sync::atomic::AtomicBool;

use nalgebra::{DMatrix, DVector, SVector};
use serde_json::{json, Value};

use super::excitation::{Multisine, COORDINATE_FACTORS, FREQUENCIES_HZ, TORQUE_SHARE};
use super::fit::{zero_phase, FitError, FitSettings, Sample, MAX_CONDITION};
use super::{IdentifyError, IdentifyRequest, With, MAX_RESIDUAL, MIN_FORCE_N};
use crate::controller::nominal_arm::LinkInertia;
use crate::experiment::Config;
use crate::model::chain::{ChainDescription, SerialChain};
use crate::model::constrained_arm::{ArmCase, ConstrainedArm};
use crate::model::regressor::{BaseParameters, Regressor, PER_BODY, STANDARD_NAMES};
use crate::model::ConstraintKinematics;
use nncomp_core::arm_setup::{with_arm, ArmVisitor};

/// The exciting motion of an arm: a multisine on each free coordinate
/// about the start, with frequencies of its own ([`COORDINATE_FACTORS`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMotion {
    /// One per free coordinate, first to last; displacements (centre 0).
    pub coordinates: Vec<Multisine>,
    /// How many of them are positions in the surface's plane (m): 1 for a
    /// planar arm, 2 for a spatial one; the rest are angles (rad).
    pub positional: usize,
}

impl ArmMotion {
    /// The motion of an arm of `case` with `free` coordinates: positions
    /// within `range_m` and `max_speed_m_s`, angles within `range_rad` and
    /// `max_rate_rad_s` (bounds of each coordinate's sum of sines).
    pub fn bounded(case: ArmCase, free: usize, req: &IdentifyRequest) -> Self {
        let positional = match case {
            ArmCase::Planar => 1,
            ArmCase::Spatial => 2,
        }
        .min(free);
        let coordinates = (0..free)
            .map(|k| {
                let factor = COORDINATE_FACTORS[k % COORDINATE_FACTORS.len()];
                if k < positional {
                    Multisine::bounded_at(0.0, req.range_m, req.max_speed_m_s, factor)
                } else {
                    Multisine::bounded_at(0.0, req.range_rad, req.max_rate_rad_s, factor)
                }
            })
            .collect();
        Self {
            coordinates,
            positional,
        }
    }

    /// The waypoints CSV (`t_s,r_pd_m,r_pd_2,...`, the displacements from
    /// the start) over `duration_s`.
    pub fn waypoints_csv(&self, duration_s: f64) -> String {
        let step = super::excitation::WAYPOINT_STEP_S;
        let mut text = String::from("t_s,r_pd_m");
        for k in 2..=self.coordinates.len() {
            text.push_str(&format!(",r_pd_{k}"));
        }
        text.push('\n');
        let steps = (duration_s / step).ceil() as usize;
        for i in 0..=steps {
            let t = i as f64 * step;
            text.push_str(&format!("{t:.6}"));
            for c in &self.coordinates {
                text.push_str(&format!(",{:.12}", c.position(t)));
            }
            text.push('\n');
        }
        text
    }

    /// The frequencies it moves at, Hz (for the report).
    pub fn frequencies_hz(&self) -> Vec<Vec<f64>> {
        self.coordinates
            .iter()
            .map(|c| {
                FREQUENCIES_HZ
                    .iter()
                    .map(|f| f * c.frequency_factor)
                    .collect()
            })
            .collect()
    }
}

/// One base parameter as fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseEstimate {
    /// What it is: its leading standard parameter and the multiples of
    /// the others it adds (`joint2.h_x + 0.35 joint3.m`).
    pub name: String,
    /// The fitted value.
    pub value: f64,
    /// The nominal model's value.
    pub nominal: f64,
    /// Its standard error in the excited directions (residuals taken
    /// independent over `1 / (2 f_c)`); 0 for a parameter the motion did
    /// not excite.
    pub standard_error: f64,
    /// How much of it the motion excited, 0 to 1: 1 is fitted, 0 kept at
    /// the nominal value.
    pub excited: f64,
}

/// The fit of an arm and how far to trust it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFit {
    /// The joints, base to tool.
    pub joints: Vec<String>,
    /// The base parameters.
    pub base: Vec<BaseEstimate>,
    /// Directions of the base parameters the motion excited (of
    /// `base.len()`).
    pub excited: usize,
    /// Condition number of the excited part of the column-scaled
    /// regressor.
    pub condition: f64,
    /// The fitted bodies (`None`: a mass that came out not positive).
    pub links: Vec<Option<LinkInertia>>,
    /// The fitted chain's standard parameters, base to tool.
    pub standard: Vec<f64>,
    /// `|b - A theta| / |b|` along the surface, the fit.
    pub residual_relative: f64,
    /// The same of the nominal model.
    pub nominal_residual_relative: f64,
    /// RMS of the predicted minus the filtered measured force, N.
    pub force_residual_rms_n: f64,
    /// RMS of the filtered measured force, N.
    pub force_rms_n: f64,
    /// Rows (samples) used.
    pub rows: usize,
    /// Recorded configurations whose fitted `M(q)` is not positive
    /// definite (of [`Self::configurations`]).
    pub indefinite: usize,
    /// Recorded configurations checked (every 20th sample).
    pub configurations: usize,
    /// Bodies whose fitted inertia about the centre of mass is not a
    /// physical one (an eigenvalue below 0, or the triangle inequality
    /// broken): their names.
    pub unphysical: Vec<String>,
}

/// Length scale of the pseudo-inertia's coordinates, m.
const LENGTH_SCALE_M: f64 = 0.1;

/// A body's standard parameters as the scaled pseudo-inertia (Wensing,
/// Kim and Slotine 2017): `J = [Sigma h; h^T m]`, `Sigma = tr(I)/2 1 - I`
/// the second moment of mass, with lengths in units of
/// [`LENGTH_SCALE_M`] and masses in units of `unit_kg`, as ten numbers
/// whose Euclidean norm is `J`'s Frobenius norm. A body is physical
/// exactly when `J` is positive semidefinite, a convex set of `pi`.
fn to_pseudo(p: &[f64], unit_kg: f64) -> [f64; PER_BODY] {
    let (l, r2) = (LENGTH_SCALE_M, std::f64::consts::SQRT_2);
    let half_trace = 0.5 * (p[4] + p[5] + p[6]);
    let s = 1.0 / (unit_kg * l * l);
    let hs = r2 / (unit_kg * l);
    [
        (half_trace - p[4]) * s,
        (half_trace - p[5]) * s,
        (half_trace - p[6]) * s,
        -p[7] * s * r2,
        -p[8] * s * r2,
        -p[9] * s * r2,
        p[1] * hs,
        p[2] * hs,
        p[3] * hs,
        p[0] / unit_kg,
    ]
}

/// The inverse of [`to_pseudo`].
fn from_pseudo(y: &[f64], unit_kg: f64) -> [f64; PER_BODY] {
    let (l, r2) = (LENGTH_SCALE_M, std::f64::consts::SQRT_2);
    let s = unit_kg * l * l;
    let (sxx, syy, szz) = (y[0] * s, y[1] * s, y[2] * s);
    let trace = sxx + syy + szz;
    [
        y[9] * unit_kg,
        y[6] * unit_kg * l / r2,
        y[7] * unit_kg * l / r2,
        y[8] * unit_kg * l / r2,
        trace - sxx,
        trace - syy,
        trace - szz,
        -y[3] * s / r2,
        -y[4] * s / r2,
        -y[5] * s / r2,
    ]
}

/// The 4 x 4 pseudo-inertia of [`to_pseudo`]'s ten numbers.
fn pseudo_matrix(y: &[f64]) -> nalgebra::Matrix4<f64> {
    let r2 = std::f64::consts::SQRT_2;
    let (xy, xz, yz) = (y[3] / r2, y[4] / r2, y[5] / r2);
    let (hx, hy, hz) = (y[6] / r2, y[7] / r2, y[8] / r2);
    nalgebra::Matrix4::new(
        y[0], xy, xz, hx, xy, y[1], yz, hy, xz, yz, y[2], hz, hx, hy, hz, y[9],
    )
}

/// The ten numbers of a pseudo-inertia.
fn pseudo_vector(j: &nalgebra::Matrix4<f64>) -> [f64; PER_BODY] {
    let r2 = std::f64::consts::SQRT_2;
    [
        j[(0, 0)],
        j[(1, 1)],
        j[(2, 2)],
        j[(0, 1)] * r2,
        j[(0, 2)] * r2,
        j[(1, 2)] * r2,
        j[(0, 3)] * r2,
        j[(1, 3)] * r2,
        j[(2, 3)] * r2,
        j[(3, 3)],
    ]
}

/// Iterations of [`lift`]'s alternating projections.
const LIFT_ITERATIONS: usize = 5000;

/// Standard parameters that meet the fit, `C K pi = c` (the fitted
/// directions of the base parameters: `C` the excited eigen-directions
/// of the scaled normal matrix, rows in `theta_b`), near `nominal` and
/// physical where that can be had: alternating projections (von Neumann)
/// between the parameters that meet the fit (an affine set) and those
/// whose every pseudo-inertia is positive semidefinite (a convex cone), in
/// the pseudo-inertias' coordinates (`to_pseudo`, mass in units of each
/// body's nominal mass). It starts from the nominal parameters and ends on
/// the affine set, so the fitted directions hold exactly whether or not a
/// physical set was reached; the directions the motion did not excite are
/// left free, which is what lets the two sets meet (a mix of fitted and
/// nominal base parameters is often no physical body).
pub fn lift(
    base: &BaseParameters,
    nominal: &[f64],
    fitted: &DMatrix<f64>,
    target: &DVector<f64>,
) -> Vec<f64> {
    let bodies = nominal.len() / PER_BODY;
    let units: Vec<f64> = (0..bodies)
        .map(|b| nominal[b * PER_BODY].max(1e-3))
        .collect();
    let to_y = |pi: &[f64]| -> DVector<f64> {
        DVector::from_iterator(
            pi.len(),
            (0..bodies).flat_map(|b| to_pseudo(&pi[b * PER_BODY..(b + 1) * PER_BODY], units[b])),
        )
    };
    let to_pi = |y: &DVector<f64>| -> Vec<f64> {
        (0..bodies)
            .flat_map(|b| from_pseudo(&y.as_slice()[b * PER_BODY..(b + 1) * PER_BODY], units[b]))
            .collect()
    };
    // The affine set in y: A y = theta, A = K T^-1 (T: pi -> y, linear).
    let n = nominal.len();
    let mut t_inverse = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let mut e = DVector::<f64>::zeros(n);
        e[j] = 1.0;
        t_inverse.set_column(j, &DVector::from_vec(to_pi(&e)));
    }
    let a = fitted * &base.combination * t_inverse;
    let gram = (&a * a.transpose())
        .cholesky()
        .expect("K has full row rank (it holds the identity on the base columns)");
    let onto_affine = |y: &DVector<f64>| -> DVector<f64> {
        let gap = &a * y - target;
        y - a.transpose() * gram.solve(&gap)
    };
    let physical_y = |y: &DVector<f64>| -> bool {
        (0..bodies).all(|b| {
            let e = pseudo_matrix(&y.as_slice()[b * PER_BODY..(b + 1) * PER_BODY])
                .symmetric_eigenvalues();
            e.min() >= 1e-9 * e.max()
        })
    };
    let mut y = onto_affine(&to_y(nominal));
    for _ in 0..LIFT_ITERATIONS {
        if physical_y(&y) {
            break;
        }
        for b in 0..bodies {
            let slot = b * PER_BODY..(b + 1) * PER_BODY;
            let eigen = pseudo_matrix(&y.as_slice()[slot.clone()]).symmetric_eigen();
            // A little inside the cone, so that the affine step back keeps
            // it positive once the two sets are close.
            let floor = 1e-6 * eigen.eigenvalues.max().max(0.0);
            let clipped = eigen.eigenvalues.map(|l| l.max(floor));
            let j = eigen.eigenvectors
                * nalgebra::Matrix4::from_diagonal(&clipped)
                * eigen.eigenvectors.transpose();
            for (k, v) in slot.zip(pseudo_vector(&j)) {
                y[k] = v;
            }
        }
        y = onto_affine(&y);
    }
    to_pi(&y)
}

/// Whether an inertia about the centre of mass is a physical one.
fn physical(body: &LinkInertia) -> bool {
    let [xx, yy, zz, xy, xz, yz] = body.inertia_kg_m2;
    let i = nalgebra::Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
    let e = i.symmetric_eigenvalues();
    let (a, b, c) = (e[0], e[1], e[2]);
    let tol = 1e-12;
    a >= -tol && b >= -tol && c >= -tol && a + b >= c - tol && a + c >= b - tol && b + c >= a - tol
}

/// Fits the base parameters of `arm` (whose nominal chain is `nominal`,
/// joints `joints`) to `segments`.
pub fn fit_arm<const N: usize, const P: usize>(
    segments: &[Vec<Sample>],
    arm: &ConstrainedArm<N, P>,
    nominal: &ChainDescription,
    joints: &[String],
    settings: &FitSettings,
) -> Result<ArmFit, FitError> {
    let t = settings.period_s;
    let chain = SerialChain::<N>::new(nominal).expect("the nominal chain was built at load");
    let regressor = Regressor::new(&chain);
    let base = BaseParameters::of(&regressor, 40);
    let r = base.count();
    let mut g = DMatrix::<f64>::zeros(r, r);
    let mut h = DVector::<f64>::zeros(r);
    let mut bb = 0.0;
    let mut rows = 0;
    let mut force_rows: Vec<(DVector<f64>, f64, f64)> = Vec::new();
    let mut configurations: Vec<SVector<f64, N>> = Vec::new();
    let margin = settings.margin.max(1);
    for segment in segments {
        let n = segment.len();
        if n < 2 * margin + 3 {
            continue;
        }
        let filtered = |x: Vec<f64>| zero_phase(&x, settings.cutoff_hz, t);
        let q: Vec<Vec<f64>> = (0..N)
            .map(|j| filtered(segment.iter().map(|s| s.q[j]).collect()))
            .collect();
        // The torque at a sample: the mean of the commands held before and
        // after it, as for the five-bar.
        let tau: Vec<Vec<f64>> = (0..N)
            .map(|j| {
                filtered(
                    (0..n)
                        .map(|k| 0.5 * (segment[k.saturating_sub(1)].tau[j] + segment[k].tau[j]))
                        .collect(),
                )
            })
            .collect();
        let lambda = filtered(segment.iter().map(|s| s.lambda).collect());
        for k in margin..n - margin {
            let qk = SVector::<f64, N>::from_fn(|j, _| q[j][k]);
            let dq = SVector::<f64, N>::from_fn(|j, _| (q[j][k + 1] - q[j][k - 1]) / (2.0 * t));
            let ddq = SVector::<f64, N>::from_fn(|j, _| {
                (q[j][k + 1] - 2.0 * q[j][k] + q[j][k - 1]) / (t * t)
            });
            let a = arm.constraint_jacobian(&qk);
            let norm2 = a.norm_squared();
            if !(norm2 > 0.0 && norm2.is_finite()) {
                continue;
            }
            let y = regressor.at(&qk, &dq, &ddq);
            let yb = y.select_columns(base.independent.iter());
            let a = DVector::from_fn(N, |j, _| a[j]);
            let tau_k = DVector::from_fn(N, |j, _| tau[j][k]);
            let along = DMatrix::identity(N, N) - &a * a.transpose() / norm2;
            let rows_k = &along * &yb;
            let b_k = &along * &tau_k;
            g += rows_k.transpose() * &rows_k;
            h += rows_k.transpose() * &b_k;
            bb += b_k.norm_squared();
            rows += 1;
            force_rows.push((
                yb.transpose() * &a / norm2,
                a.dot(&tau_k) / norm2,
                lambda[k],
            ));
            if k % 20 == 0 {
                configurations.push(qk);
            }
        }
    }
    let needed = 100;
    if rows < needed {
        return Err(FitError::TooFew { rows, needed });
    }

    // Column scaling, then the eigen-directions of the normal matrix.
    let d = DVector::from_fn(r, |j, _| g[(j, j)].sqrt());
    let floor = d.max() * 1e-12;
    let d = d.map(|x| x.max(floor).max(f64::MIN_POSITIVE));
    let gs = DMatrix::from_fn(r, r, |i, j| g[(i, j)] / (d[i] * d[j]));
    let hs = DVector::from_fn(r, |i, _| h[i] / d[i]);
    let eigen = gs.clone().symmetric_eigen();
    let largest = eigen.eigenvalues.max();
    let nominal_pi = nominal.standard_parameters();
    let theta0 = DVector::from_vec(base.of_standard(&nominal_pi));
    let phi0 = theta0.component_mul(&d);
    let gap = &hs - &gs * &phi0;
    let mut phi = phi0.clone();
    let mut directions: Vec<DVector<f64>> = Vec::new();
    let mut spread = DMatrix::<f64>::zeros(r, r);
    let mut share = DVector::<f64>::zeros(r);
    let (mut excited, mut smallest) = (0, largest);
    for i in 0..r {
        let l = eigen.eigenvalues[i];
        if !(l > 0.0 && largest / l <= MAX_CONDITION * MAX_CONDITION) {
            continue;
        }
        let v = eigen.eigenvectors.column(i);
        phi += v * (v.dot(&gap) / l);
        directions.push(v.into_owned());
        spread += v * v.transpose() / l;
        share += v.component_mul(&v);
        excited += 1;
        smallest = smallest.min(l);
    }
    if excited == 0 {
        return Err(FitError::IllConditioned {
            condition: f64::INFINITY,
            limit: MAX_CONDITION,
        });
    }
    let theta = phi.component_div(&d);
    let residual2 =
        |th: &DVector<f64>| (bb - 2.0 * th.dot(&h) + (th.transpose() * &g * th)[0]).max(0.0);
    let (res, res0) = (residual2(&theta), residual2(&theta0));
    // Each sample gives N - 1 independent rows along the surface.
    let dof = (rows * (N - 1)).saturating_sub(excited).max(1) as f64;
    let correlation = (1.0 / (2.0 * settings.cutoff_hz * t)).max(1.0);
    let sigma2 = res / dof * correlation;

    // The fitted directions in theta_b: v_i^T D theta_b = v_i^T phi.
    let rows_c = DMatrix::from_fn(excited, r, |i, j| directions[i][j] * d[j]);
    let target = DVector::from_fn(excited, |i, _| directions[i].dot(&phi));
    let standard = lift(&base, &nominal_pi, &rows_c, &target);
    // What the bodies give, the unexcited directions as the lift left them.
    let theta = DVector::from_vec(base.of_standard(&standard));
    let res = residual2(&theta);
    let fitted = nominal.with_standard_parameters(&standard);
    let base_estimates = (0..r)
        .map(|j| BaseEstimate {
            name: base.describe(j, joints),
            value: theta[j],
            nominal: theta0[j],
            standard_error: (spread[(j, j)] * sigma2).sqrt() / d[j],
            excited: share[j].clamp(0.0, 1.0),
        })
        .collect();
    let links: Vec<Option<LinkInertia>> = fitted
        .links
        .iter()
        .map(|l| LinkInertia::of(&l.inertia))
        .collect();
    let unphysical = links
        .iter()
        .zip(joints)
        .filter(|(l, _)| l.as_ref().is_some_and(|b| !physical(b)))
        .map(|(_, name)| name.clone())
        .collect();
    let indefinite = if links.iter().all(Option::is_some) {
        let chain = SerialChain::<N>::new(&fitted).expect("positive masses, finite numbers");
        configurations
            .iter()
            .filter(|q| chain.mass_matrix(q).cholesky().is_none())
            .count()
    } else {
        configurations.len()
    };
    let (mut diff2, mut force2) = (0.0, 0.0);
    for (row, tau_n, measured) in &force_rows {
        let predicted = row.dot(&theta) - tau_n;
        diff2 += (predicted - measured).powi(2);
        force2 += measured * measured;
    }
    let count = force_rows.len() as f64;
    Ok(ArmFit {
        joints: joints.to_vec(),
        base: base_estimates,
        excited,
        condition: (largest / smallest).sqrt(),
        links,
        standard,
        residual_relative: (res / bb).sqrt(),
        nominal_residual_relative: (res0 / bb).sqrt(),
        force_residual_rms_n: (diff2 / count).sqrt(),
        force_rms_n: (force2 / count).sqrt(),
        rows,
        indefinite,
        configurations: configurations.len(),
        unphysical,
    })
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::constrained_arm::ConstrainedArm;

    fn request() -> IdentifyRequest {
        IdentifyRequest {
            instance: "test".into(),
            preset: "planar3-wall".into(),
            config: None,
            lockstep: true,
            duration_s: 12.0,
            range_m: 0.12,
            max_speed_m_s: 0.3,
            range_rad: 0.3,
            max_rate_rad_s: 0.8,
            cutoff_hz: 10.0,
            scratch: std::env::temp_dir(),
        }
    }

    /// 12 s of the exciting motion on planar3-wall's wall, the torque a
    /// device of the shipped chain times 1.3 needs at each interval's
    /// middle, pressing 10 N, plus viscous joint friction `friction` N m
    /// s/rad; fitted against the shipped chain.
    struct Synthetic {
        friction: f64,
    }

    impl ArmVisitor for Synthetic {
        type Output = (ArmFit, Vec<f64>);
        fn visit<const N: usize, const P: usize>(
            self,
            arm: ConstrainedArm<N, P>,
            description: &ChainDescription,
        ) -> Self::Output {
            let truth = description.with_inertia_scaled(1.3);
            let chain = SerialChain::<N>::new(&truth).unwrap();
            let motion = ArmMotion::bounded(arm.case(), P, &request());
            let start = arm.task_position(&arm.home());
            let q = |t: f64| {
                let r =
                    start + SVector::<f64, P>::from_fn(|k, _| motion.coordinates[k].position(t));
                arm.inverse_kinematics_from(&arm.home(), &r)
                    .expect("on the wall")
            };
            let (period, h) = (0.001, 1e-4);
            let pad = |v: &SVector<f64, N>| {
                let mut out = [0.0; crate::wire::MAX_JOINTS];
                out[..N].copy_from_slice(v.as_slice());
                out
            };
            let samples: Vec<Sample> = (0..12_000)
                .map(|i| {
                    let t = i as f64 * period;
                    let mid = t + 0.5 * period;
                    let (a, b, c) = (q(mid - h), q(mid), q(mid + h));
                    let dq = (c - a) / (2.0 * h);
                    let ddq = (c - 2.0 * b + a) / (h * h);
                    let j = arm.constraint_jacobian(&b);
                    let tau = chain.inverse_dynamics(&b, &dq, &ddq) - j.transpose() * 10.0
                        + dq * self.friction;
                    Sample {
                        t_s: t,
                        q: pad(&q(t)),
                        tau: pad(&tau),
                        lambda: 10.0,
                    }
                })
                .collect();
            let settings = FitSettings {
                period_s: period,
                cutoff_hz: 10.0,
                margin: 500,
            };
            let joints: Vec<String> = description.links.iter().map(|l| l.name.clone()).collect();
            let fit = fit_arm(&[samples], &arm, description, &joints, &settings).expect("a fit");
            let regressor = Regressor::new(&SerialChain::<N>::new(description).unwrap());
            let base = BaseParameters::of(&regressor, 40);
            (fit, base.of_standard(&truth.standard_parameters()))
        }
    }

    fn synthetic(friction: f64) -> (ArmFit, Vec<f64>) {
        let c = Config::preset("planar3-wall").expect("the preset");
        with_arm(&c.robot, &c.surface, Synthetic { friction })
            .expect("the arm")
            .0
    }

    #[test]
    fn planar3_s_base_parameters_come_back_from_its_motion_on_the_wall() {
        let (fit, truth) = synthetic(0.0);
        assert_eq!(verdict(&fit), None);
        assert_eq!(fit.excited, 9);
        for (b, t) in fit.base.iter().zip(&truth) {
            assert!(
                (b.value - t).abs() <= 2e-3 * t.abs().max(0.1),
                "{}: {} against {t}",
                b.name,
                b.value
            );
        }
        assert!(fit.unphysical.is_empty(), "{:?}", fit.unphysical);
    }

    #[test]
    fn an_arm_with_joint_friction_is_refused_as_not_this_chain() {
        let (fit, _) = synthetic(3.0);
        let reason = verdict(&fit).expect("refused");
        eprintln!("3 N m s/rad of friction: {reason}");
        assert!(
            reason.contains("not this URDF's chain") || reason.contains("is not that chain"),
            "{reason}"
        );
        assert!(reason.contains("joint friction"), "{reason}");
    }

    #[test]
    fn the_lift_gives_the_base_parameters_asked_for_and_moves_little() {
        let text = include_str!("../../presets/robots/planar3.urdf");
        let mut o = crate::model::urdf::UrdfOptions::new("tool");
        o.gravity_m_s2 = [0.0, -9.81, 0.0];
        let d = crate::model::urdf::UrdfModel::parse(text, &o)
            .unwrap()
            .description;
        let chain = SerialChain::<3>::new(&d).unwrap();
        let base = BaseParameters::of(&Regressor::new(&chain), 40);
        let pi0 = d.standard_parameters();
        let truth = d.with_inertia_scaled(1.3).standard_parameters();
        let theta = DVector::from_vec(base.of_standard(&truth));
        let all = DMatrix::identity(base.count(), base.count());
        let pi = lift(&base, &pi0, &all, &theta);
        let back = DVector::from_vec(base.of_standard(&pi));
        assert!((back - &theta).norm() < 1e-9 * theta.norm());
        // Every body it gives is physical (the truth is, so the two sets
        // meet), and the round trip through the pseudo-inertia is exact.
        let fitted = d.with_standard_parameters(&pi);
        for link in &fitted.links {
            let body = LinkInertia::of(&link.inertia).expect("a mass");
            assert!(physical(&body), "{}: {body:?}", link.name);
        }
        let p: Vec<f64> = (0..10).map(|k| 0.1 * k as f64 + 0.3).collect();
        let back = from_pseudo(&to_pseudo(&p, 2.0), 2.0);
        for (a, b) in p.iter().zip(back) {
            assert!((a - b).abs() < 1e-14);
        }
    }
}
