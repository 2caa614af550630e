//! The least-squares fit of the five-bar's four coefficients (eqs. 43-44)
//! to a recorded motion on the wall.
//!
//! The dynamics are linear in `theta = (m11, m22, m12, c)`:
//!
//! ```text
//! M(q) q'' + C(q, q') q' = Y(q, q', q'') theta = tau + J^T lambda       (eqs. 1, 43-44)
//!
//! Y = [ q1''   0      -cos(q2 - q1) q2''    sin(q2 - q1) q2'^2 ]
//!     [ 0      q2''   -cos(q2 - q1) q1''   -sin(q2 - q1) q1'^2 ]
//! ```
//!
//! The wall's force acts along `J^T` only (a frictionless wall), so the
//! row along the wall, `t^T Y theta = t^T tau` with `t` a unit vector
//! with `J t = 0`, does not contain it: the fit needs no model of the
//! contact, rigid or compliant. The measured force checks the fit
//! instead: the model predicts `lambda = J (Y theta - tau) / |J|^2`.
//!
//! The angles are low-passed forward and backward (a zero-phase
//! second-order Butterworth filter, [`zero_phase`]) and differenced
//! twice; the torque goes through the same filter, so that both sides of
//! the equation see the same delay-free attenuation. The torque of a
//! sample is the mean of the two commands held on either side of it (the
//! plant holds each command for one period), the time the central
//! difference of the angles stands for.

use nalgebra::{DMatrix, DVector, Matrix1x4, Matrix2x4, Vector2};

use crate::model::five_bar::FiveBarKinematics;
use crate::model::ConstraintKinematics;
use crate::wire::MAX_JOINTS;

/// The fitted coefficients in the order of `[controller.nominal]`.
pub const PARAMETERS: [&str; 4] = ["m11", "m22", "m12", "coriolis"];

/// One sample of a motion: what the state said and the torque the plant
/// applied from this state to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Plant time, s.
    pub t_s: f64,
    /// Joint angles, rad (the first `joint_count` slots; a five-bar's two).
    pub q: [f64; MAX_JOINTS],
    /// The torque applied from this state to the next, N m.
    pub tau: [f64; MAX_JOINTS],
    /// The measured contact force, N (positive pressing).
    pub lambda: f64,
}

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Sample period, s.
    pub period_s: f64,
    /// Cutoff of the zero-phase low-pass, Hz.
    pub cutoff_hz: f64,
    /// Samples dropped at each end of a segment (the filter's start).
    pub margin: usize,
}

/// The fit and how far to trust it.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// `theta = (m11, m22, m12, coriolis)`, kg m^2.
    pub theta: [f64; 4],
    /// Standard errors of `theta`, kg m^2 (residuals taken independent
    /// over `1 / (2 f_c)`, the filter's correlation length).
    pub standard_error: [f64; 4],
    /// `|b - A theta| / |b|` of the row along the wall.
    pub residual_relative: f64,
    /// Condition number of the column-scaled regressor.
    pub condition: f64,
    /// RMS of the predicted minus the filtered measured force, N.
    pub force_residual_rms_n: f64,
    /// RMS of the filtered measured force, N.
    pub force_rms_n: f64,
    /// Rows used.
    pub rows: usize,
}

/// The second-order Butterworth low-pass at `cutoff_hz`, run forward then
/// backward over `x` (zero phase, the squared magnitude). Each pass starts
/// at rest at its first value.
pub fn zero_phase(x: &[f64], cutoff_hz: f64, period_s: f64) -> Vec<f64> {
    let k = (std::f64::consts::PI * cutoff_hz * period_s).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
    let pass = |input: &mut dyn Iterator<Item = f64>| -> Vec<f64> {
        let mut out = Vec::with_capacity(x.len());
        let (mut x1, mut x2, mut y1, mut y2) = (f64::NAN, 0.0, 0.0, 0.0);
        for v in input {
            if x1.is_nan() {
                (x1, x2, y1, y2) = (v, v, v, v);
            }
            let y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1, y2, y1) = (x1, v, y1, y);
            out.push(y);
        }
        out
    };
    let forward = pass(&mut x.iter().copied());
    let mut backward = pass(&mut forward.iter().rev().copied());
    backward.reverse();
    backward
}

/// The regressor `Y(q, q', q'')` of eqs. (43)-(44) in `theta`.
pub fn regressor(q: &Vector2<f64>, dq: &Vector2<f64>, ddq: &Vector2<f64>) -> Matrix2x4<f64> {
    let (s, c) = (q[1] - q[0]).sin_cos();
    Matrix2x4::new(
        ddq[0],
        0.0,
        -c * ddq[1],
        s * dq[1] * dq[1],
        0.0,
        ddq[1],
        -c * ddq[0],
        -s * dq[0] * dq[0],
    )
}

/// Why a fit was not made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Too few clean samples.
    #[error("{rows} usable samples: the fit needs at least {needed} (a clean stretch of the run longer than twice the filter margin)")]
    TooFew {
        /// Rows found.
        rows: usize,
        /// Rows needed.
        needed: usize,
    },
    /// The regressor's columns are nearly dependent.
    #[error("the motion does not separate the parameters: the regressor's condition number is {condition:.3e} (at most {limit:e}); widen the range (--range-m) or the speed (--max-speed)")]
    IllConditioned {
        /// Its condition number.
        condition: f64,
        /// The most accepted.
        limit: f64,
    },
}

/// Most accepted condition number of the column-scaled regressor.
pub const MAX_CONDITION: f64 = 1e3;

/// Fits `theta` to `segments`, each a run of consecutive samples.
pub fn fit(
    segments: &[Vec<Sample>],
    kinematics: &FiveBarKinematics,
    settings: &FitSettings,
) -> Result<Fit, FitError> {
    let t = settings.period_s;
    let mut rows: Vec<Matrix1x4<f64>> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
    let mut force_rows: Vec<(Matrix1x4<f64>, f64, f64)> = Vec::new();
    for segment in segments {
        let n = segment.len();
        if n < 2 * settings.margin + 3 {
            continue;
        }
        let filtered = |f: &dyn Fn(&Sample) -> f64| {
            let x: Vec<f64> = segment.iter().map(f).collect();
            zero_phase(&x, settings.cutoff_hz, t)
        };
        let q1 = filtered(&|s| s.q[0]);
        let q2 = filtered(&|s| s.q[1]);
        // The torque at a sample: the mean of the commands held before and
        // after it (the first sample has only the one after).
        let centred = |j: usize| -> Vec<f64> {
            let x: Vec<f64> = (0..n)
                .map(|k| 0.5 * (segment[k.saturating_sub(1)].tau[j] + segment[k].tau[j]))
                .collect();
            zero_phase(&x, settings.cutoff_hz, t)
        };
        let (tau1, tau2) = (centred(0), centred(1));
        let lambda = filtered(&|s| s.lambda);
        for k in settings.margin.max(1)..n - settings.margin.max(1) {
            let q = Vector2::new(q1[k], q2[k]);
            let dq = Vector2::new(q1[k + 1] - q1[k - 1], q2[k + 1] - q2[k - 1]) / (2.0 * t);
            let ddq = Vector2::new(
                q1[k + 1] - 2.0 * q1[k] + q1[k - 1],
                q2[k + 1] - 2.0 * q2[k] + q2[k - 1],
            ) / (t * t);
            let y = regressor(&q, &dq, &ddq);
            let j = kinematics.constraint_jacobian(&q);
            let norm = j.norm();
            if norm == 0.0 || !norm.is_finite() {
                continue;
            }
            let along = Vector2::new(j[1], -j[0]) / norm;
            let tau = Vector2::new(tau1[k], tau2[k]);
            rows.push(along.transpose() * y);
            rhs.push(along.dot(&tau));
            let normal = Vector2::new(j[0], j[1]) / (norm * norm);
            force_rows.push((normal.transpose() * y, normal.dot(&tau), lambda[k]));
        }
    }
    let needed = 100;
    if rows.len() < needed {
        return Err(FitError::TooFew {
            rows: rows.len(),
            needed,
        });
    }
    let a = DMatrix::from_fn(rows.len(), 4, |i, j| rows[i][j]);
    let b = DVector::from_vec(rhs);
    let scale = DVector::from_fn(4, |j, _| a.column(j).norm().max(f64::MIN_POSITIVE));
    let scaled = DMatrix::from_fn(a.nrows(), 4, |i, j| a[(i, j)] / scale[j]);
    let svd = scaled.clone().svd(true, true);
    let (largest, smallest) = (svd.singular_values.max(), svd.singular_values.min());
    let condition = largest / smallest;
    if !condition.is_finite() || condition > MAX_CONDITION {
        return Err(FitError::IllConditioned {
            condition,
            limit: MAX_CONDITION,
        });
    }
    let solution = svd.solve(&b, 0.0).expect("both factors were computed");
    let theta = DVector::from_fn(4, |j, _| solution[j] / scale[j]);
    let residual = &b - &a * &theta;
    let rows_n = a.nrows();
    let sigma2 = residual.norm_squared() / (rows_n - 4) as f64;
    // Residuals of filtered data are correlated over about 1 / (2 f_c):
    // count independent samples over that length.
    let correlation = (1.0 / (2.0 * settings.cutoff_hz * t)).max(1.0);
    let normal = scaled.transpose() * &scaled;
    let covariance = normal
        .try_inverse()
        .expect("a well-conditioned regressor has an invertible normal matrix")
        * (sigma2 * correlation);
    let mut standard_error = [0.0; 4];
    let mut out = [0.0; 4];
    for j in 0..4 {
        out[j] = theta[j];
        standard_error[j] = covariance[(j, j)].sqrt() / scale[j];
    }
    let theta4 = nalgebra::Vector4::new(out[0], out[1], out[2], out[3]);
    let (mut diff2, mut force2) = (0.0, 0.0);
    for (row, tau_n, measured) in &force_rows {
        let predicted = (row * theta4)[0] - tau_n;
        diff2 += (predicted - measured).powi(2);
        force2 += measured * measured;
    }
    let count = force_rows.len() as f64;
    Ok(Fit {
        theta: out,
        standard_error,
        residual_relative: residual.norm() / b.norm(),
        condition,
        force_residual_rms_n: (diff2 / count).sqrt(),
        force_rms_n: (force2 / count).sqrt(),
        rows: rows_n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::excitation::Multisine;
    use crate::identify::verdict;
    use crate::model::five_bar::FiveBarDynamics;
    use crate::model::RobotDynamics;
    use nalgebra::Vector1;

    const T: f64 = 0.001;

    /// 12 s of the default motion on the paper's wall, with the torque a
    /// device needs at each interval's middle (`device(q, q', q'')`,
    /// pressing with 10 N).
    fn motion(
        device: impl Fn(&Vector2<f64>, &Vector2<f64>, &Vector2<f64>) -> Vector2<f64>,
    ) -> Vec<Sample> {
        let k = FiveBarKinematics::PAPER;
        let m = Multisine::bounded(0.35, 0.12, 0.3);
        let q = |t: f64| {
            k.inverse_kinematics_on_constraint(&Vector1::new(m.position(t)))
                .expect("on the wall")
        };
        let h = 1e-4;
        (0..12_000)
            .map(|i| {
                let t = i as f64 * T;
                let mid = t + 0.5 * T;
                let (a, b, c) = (q(mid - h), q(mid), q(mid + h));
                let dq = (c - a) / (2.0 * h);
                let ddq = (c - 2.0 * b + a) / (h * h);
                let j = k.constraint_jacobian(&b);
                let tau = device(&b, &dq, &ddq) - j.transpose() * Vector1::new(10.0);
                Sample {
                    t_s: t,
                    q: crate::wire::padded(q(t).into()),
                    tau: crate::wire::padded(tau.into()),
                    lambda: 10.0,
                }
            })
            .collect()
    }

    fn settings() -> FitSettings {
        FitSettings {
            period_s: T,
            cutoff_hz: 10.0,
            margin: 500,
        }
    }

    #[test]
    fn a_five_bar_s_coefficients_come_back_from_its_motion_on_the_wall() {
        let truth = FiveBarDynamics {
            m11: 2.1,
            m22: 1.2,
            m12: 0.55,
            coriolis: 0.55,
        };
        let samples = motion(|q, dq, ddq| truth.inertia(q) * ddq + truth.coriolis(q, dq) * dq);
        let fit = fit(&[samples], &FiveBarKinematics::PAPER, &settings()).expect("a fit");
        let expected = [truth.m11, truth.m22, truth.m12, truth.coriolis];
        for (i, name) in PARAMETERS.iter().enumerate() {
            let error = fit.theta[i] / expected[i] - 1.0;
            assert!(
                error.abs() < 2e-3,
                "{name}: {} against {}",
                fit.theta[i],
                expected[i]
            );
        }
        assert!(fit.residual_relative < 1e-3, "{}", fit.residual_relative);
        assert!(
            fit.force_residual_rms_n < 0.05,
            "{}",
            fit.force_residual_rms_n
        );
        assert_eq!(verdict(&fit), None);
    }

    #[test]
    fn a_joint_space_device_with_friction_is_refused_as_not_a_five_bar() {
        // The outside check's pretend device: J q'' = tau - b q' + A^T lambda.
        let (inertia, damping) = (0.05, 0.5);
        let samples = motion(|_, dq, ddq| ddq * inertia + dq * damping);
        let fit = fit(&[samples], &FiveBarKinematics::PAPER, &settings()).expect("a fit");
        let reason = verdict(&fit).expect("refused");
        assert!(reason.contains("is not a five-bar"), "{reason}");
    }

    #[test]
    fn the_filter_passes_a_constant_and_a_slow_sine_without_delay() {
        let period = 0.001;
        let x: Vec<f64> = (0..4000)
            .map(|k| 2.0 + (std::f64::consts::TAU * 0.5 * k as f64 * period).sin())
            .collect();
        let y = zero_phase(&x, 10.0, period);
        for k in 1000..3000 {
            assert!(
                (y[k] - x[k]).abs() < 1e-4,
                "sample {k}: {} vs {}",
                y[k],
                x[k]
            );
        }
    }

    #[test]
    fn the_regressor_times_theta_is_m_q_dd_plus_c_q_d() {
        let d = FiveBarDynamics {
            m11: 2.1,
            m22: 1.3,
            m12: 0.55,
            coriolis: 0.61,
        };
        let theta = nalgebra::Vector4::new(d.m11, d.m22, d.m12, d.coriolis);
        for (q, dq, ddq) in [
            ([1.7, 3.0], [0.3, -1.2], [4.0, -2.5]),
            ([0.2, -0.9], [-2.0, 0.7], [-1.0, 3.0]),
        ] {
            let (q, dq, ddq) = (Vector2::from(q), Vector2::from(dq), Vector2::from(ddq));
            let expected = d.inertia(&q) * ddq + d.coriolis(&q, &dq) * dq;
            let got = regressor(&q, &dq, &ddq) * theta;
            assert!((got - expected).norm() < 1e-12, "{got} vs {expected}");
        }
    }
}
