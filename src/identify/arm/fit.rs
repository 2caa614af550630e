//! The least-squares fit of an arm's base parameters along the surface,
//! in the directions the motion excites, and the bodies lifted from it
//! (module docs of [`super`]).

use nalgebra::{DMatrix, DVector, SVector};

use super::lift::{lift, physical};
use crate::controller::nominal_arm::LinkInertia;
use crate::identify::fit::{zero_phase, FitError, FitSettings, Sample, MAX_CONDITION};
use crate::model::chain::{ChainDescription, SerialChain};
use crate::model::constrained_arm::ConstrainedArm;
use crate::model::regressor::{BaseParameters, Regressor};
use crate::model::ConstraintKinematics;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::Config;
    use crate::identify::arm::motion::ArmMotion;
    use crate::identify::arm::verdict;
    use crate::identify::IdentifyRequest;
    use crate::model::constrained_arm::ConstrainedArm;
    use nncomp_core::arm_setup::{with_arm, ArmVisitor};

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
}
