//! From base parameters to bodies: the standard parameters nearest the
//! nominal ones that meet the fit and are physical bodies ([`lift`]), by
//! alternating projections between an affine set and the cone of positive
//! semidefinite pseudo-inertias (Wensing, Kim and Slotine 2017).

use nalgebra::{DMatrix, DVector};

use crate::controller::nominal_arm::LinkInertia;
use crate::model::regressor::{BaseParameters, PER_BODY};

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
pub(super) fn physical(body: &LinkInertia) -> bool {
    let [xx, yy, zz, xy, xz, yz] = body.inertia_kg_m2;
    let i = nalgebra::Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
    let e = i.symmetric_eigenvalues();
    let (a, b, c) = (e[0], e[1], e[2]);
    let tol = 1e-12;
    a >= -tol && b >= -tol && c >= -tol && a + b >= c - tol && a + c >= b - tol && b + c >= a - tol
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::chain::SerialChain;
    use crate::model::regressor::Regressor;

    #[test]
    fn the_lift_gives_the_base_parameters_asked_for_and_moves_little() {
        let text = include_str!("../../../presets/robots/planar3.urdf");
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
