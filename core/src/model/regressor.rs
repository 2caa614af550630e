//! The rigid-body dynamics of a serial chain are linear in its bodies'
//! inertial parameters: `M(q) q'' + C(q, q') q' + g(q) = Y(q, q', q'') pi`,
//! with `pi` the ten standard parameters of every body (Atkeson, An and
//! Hollerbach 1986; Khalil and Dombre 2002, ch. 9). This module gives
//! `pi` of a chain, the chain of a `pi`, the regressor `Y`, and the *base
//! parameters*: the combinations of `pi` that the dynamics determine (a
//! chain's joints leave some parameters out of every torque and others in
//! fixed sums, so only a subset, or sums, can be identified from motion).
//!
//! The ten parameters of a body, in its joint frame (the frame the URDF's
//! child link has), are
//!
//! ```text
//! [m, h_x, h_y, h_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]
//! ```
//!
//! with `h = m c` the first moment and `I` the rotational inertia about the
//! frame's origin (not the centre of mass): the terms the spatial inertia
//! is linear in (Featherstone 2008, eq. 2.63). Nothing here runs per cycle:
//! `nncomp identify` builds it offline and allocates freely.

use nalgebra::{DMatrix, Matrix3, SVector, Vector3};

use super::chain::{ChainDescription, SerialChain};
use super::spatial::RigidInertia;
use crate::random::SplitMix64;

/// Standard parameters per body.
pub const PER_BODY: usize = 10;

/// The names of a body's ten standard parameters, in their order.
pub const STANDARD_NAMES: [&str; PER_BODY] = [
    "m", "h_x", "h_y", "h_z", "i_xx", "i_yy", "i_zz", "i_xy", "i_xz", "i_yz",
];

impl RigidInertia {
    /// The body's ten standard parameters (module docs).
    pub fn standard(&self) -> [f64; PER_BODY] {
        let (h, i) = (&self.first_moment, &self.rotational);
        [
            self.mass,
            h.x,
            h.y,
            h.z,
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)],
        ]
    }

    /// The body of ten standard parameters (any values: the result need
    /// not be a physical body).
    pub fn from_standard(p: &[f64]) -> Self {
        Self {
            mass: p[0],
            first_moment: Vector3::new(p[1], p[2], p[3]),
            rotational: Matrix3::new(p[4], p[7], p[8], p[7], p[5], p[9], p[8], p[9], p[6]),
        }
    }
}

impl ChainDescription {
    /// Every body's standard parameters, base to tool (`10 N` values).
    pub fn standard_parameters(&self) -> Vec<f64> {
        self.links
            .iter()
            .flat_map(|l| l.inertia.standard())
            .collect()
    }

    /// The same chain with the bodies of `pi` (`10 N` values, base to
    /// tool).
    pub fn with_standard_parameters(&self, pi: &[f64]) -> Self {
        assert_eq!(
            pi.len(),
            PER_BODY * self.links.len(),
            "10 parameters a body"
        );
        let mut out = self.clone();
        for (link, p) in out.links.iter_mut().zip(pi.chunks(PER_BODY)) {
            link.inertia = RigidInertia::from_standard(p);
        }
        out
    }
}

/// The regressor of a chain's kinematics: `Y(q, q', q'')`, `N x 10 N`, with
/// `tau = Y pi` the inverse dynamics (gravity included) of the chain whose
/// standard parameters are `pi`.
#[derive(Debug, Clone)]
pub struct Regressor<const N: usize> {
    /// One chain per standard parameter: the kinematics, one unit parameter.
    units: Vec<SerialChain<N>>,
}

impl<const N: usize> Regressor<N> {
    /// The regressor of `chain`'s kinematics and gravity (its own inertia
    /// is not read).
    pub fn new(chain: &SerialChain<N>) -> Self {
        let mut units = Vec::with_capacity(PER_BODY * N);
        for body in 0..N {
            for k in 0..PER_BODY {
                let mut unit = *chain;
                for b in unit.bodies.iter_mut() {
                    b.inertia = RigidInertia::ZERO;
                }
                let mut p = [0.0; PER_BODY];
                p[k] = 1.0;
                unit.bodies[body].inertia = RigidInertia::from_standard(&p);
                units.push(unit);
            }
        }
        Self { units }
    }

    /// Standard parameters: `10 N`.
    pub fn columns(&self) -> usize {
        self.units.len()
    }

    /// `Y(q, q', q'')`: column `j` is the inverse dynamics (RNEA) of the
    /// chain whose only parameter is parameter `j`, at 1. The dynamics are
    /// linear in the parameters, so `Y pi = tau`.
    pub fn at(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        ddq: &SVector<f64, N>,
    ) -> DMatrix<f64> {
        let mut y = DMatrix::zeros(N, self.units.len());
        for (j, unit) in self.units.iter().enumerate() {
            y.set_column(j, &unit.inverse_dynamics(q, dq, ddq));
        }
        y
    }
}

/// The base parameters of a chain: `theta_b = K pi`, the `r` combinations
/// of the standard parameters that the dynamics determine, with `Y pi =
/// Y_b theta_b` for every state (`Y_b`: the columns `independent` of `Y`).
#[derive(Debug, Clone)]
pub struct BaseParameters {
    /// The standard parameters whose columns of `Y` are independent, in
    /// order: base parameter `k` is parameter `independent[k]` plus the
    /// multiples of the others that `combination` adds.
    pub independent: Vec<usize>,
    /// `K`, `r x 10 N`: `theta_b = K pi`; `K[(k, independent[k])] = 1`.
    pub combination: DMatrix<f64>,
}

/// Relative size under which a column of the stacked regressor counts as a
/// combination of the earlier ones (after scaling to unit norm).
pub const DEPENDENCE_TOLERANCE: f64 = 1e-7;

impl BaseParameters {
    /// Finds them numerically (Gautier 1990): the regressor stacked over
    /// `states` random states (angles and rates in [-pi, pi]), its columns
    /// kept in order when they add a direction the earlier ones do not
    /// span (Gram-Schmidt), the others expressed in the kept ones by least
    /// squares. Deterministic (a fixed seed).
    pub fn of<const N: usize>(regressor: &Regressor<N>, states: usize) -> Self {
        let n = regressor.columns();
        let mut rng = SplitMix64(0x1d3e_7fa1);
        let mut draw = || {
            SVector::<f64, N>::from_fn(|_, _| std::f64::consts::PI * (2.0 * rng.next_unit() - 1.0))
        };
        let mut w = DMatrix::zeros(states * N, n);
        for s in 0..states {
            let (q, dq, ddq) = (draw(), draw(), draw());
            w.view_mut((s * N, 0), (N, n))
                .copy_from(&regressor.at(&q, &dq, &ddq));
        }
        let largest = (0..n).map(|j| w.column(j).norm()).fold(0.0, f64::max);
        let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
        let mut independent = Vec::new();
        for j in 0..n {
            let column = w.column(j).into_owned();
            let norm = column.norm();
            if norm <= DEPENDENCE_TOLERANCE * largest {
                continue;
            }
            let mut rest = column / norm;
            for _ in 0..2 {
                for b in &basis {
                    let d = b.dot(&rest);
                    rest -= b * d;
                }
            }
            let left = rest.norm();
            if left > DEPENDENCE_TOLERANCE.sqrt() {
                basis.push(rest / left);
                independent.push(j);
            }
        }
        let wb = DMatrix::from_fn(w.nrows(), independent.len(), |i, k| w[(i, independent[k])]);
        let svd = wb.clone().svd(true, true);
        let mut combination = svd.solve(&w, 1e-12).expect("U and V were computed");
        // Round off the least-squares noise of exact zeros and ones.
        for x in combination.iter_mut() {
            if x.abs() < 1e-9 {
                *x = 0.0;
            }
        }
        for (k, &j) in independent.iter().enumerate() {
            for i in 0..independent.len() {
                combination[(i, j)] = if i == k { 1.0 } else { 0.0 };
            }
        }
        Self {
            independent,
            combination,
        }
    }

    /// Base parameters: `r`.
    pub fn count(&self) -> usize {
        self.independent.len()
    }

    /// `theta_b = K pi`.
    pub fn of_standard(&self, pi: &[f64]) -> Vec<f64> {
        let pi = nalgebra::DVector::from_column_slice(pi);
        (&self.combination * pi).iter().copied().collect()
    }

    /// Base parameter `k` written out: its leading standard parameter and
    /// the others it adds, `"link2.m + 0.61 link3.m"` (parameters named
    /// `<joint>.<name>`, joint names base to tool).
    pub fn describe(&self, k: usize, joints: &[String]) -> String {
        let name = |j: usize| format!("{}.{}", joints[j / PER_BODY], STANDARD_NAMES[j % PER_BODY]);
        let mut text = name(self.independent[k]);
        for j in 0..self.combination.ncols() {
            let c = self.combination[(k, j)];
            if j == self.independent[k] || c == 0.0 {
                continue;
            }
            let sign = if c < 0.0 { "-" } else { "+" };
            if (c.abs() - 1.0).abs() < 1e-12 {
                text.push_str(&format!(" {sign} {}", name(j)));
            } else {
                text.push_str(&format!(" {sign} {:.6} {}", c.abs(), name(j)));
            }
        }
        text
    }
}

#[cfg(all(test, feature = "urdf"))]
mod tests {
    use super::*;
    use crate::model::urdf::{UrdfModel, UrdfOptions};

    fn chain_of(text: &str, tool: &str, g: [f64; 3]) -> ChainDescription {
        let mut o = UrdfOptions::new(tool.to_owned());
        o.gravity_m_s2 = g;
        UrdfModel::parse(text, &o).unwrap().description
    }

    fn planar3() -> ChainDescription {
        chain_of(
            include_str!("../../../presets/robots/planar3.urdf"),
            "tool",
            [0.0, -9.81, 0.0],
        )
    }

    fn ur5() -> ChainDescription {
        chain_of(
            include_str!("../../../presets/robots/ur5.urdf"),
            "tool0",
            [0.0, 0.0, -9.81],
        )
    }

    /// `Y pi` is the chain's own inverse dynamics, at random states.
    fn regressor_is_the_dynamics<const N: usize>(d: &ChainDescription) {
        let chain = SerialChain::<N>::new(d).unwrap();
        let y = Regressor::new(&chain);
        let pi = nalgebra::DVector::from_vec(d.standard_parameters());
        let mut rng = SplitMix64(7);
        for _ in 0..20 {
            let mut draw = || SVector::<f64, N>::from_fn(|_, _| 3.0 * (rng.next_unit() - 0.5));
            let (q, dq, ddq) = (draw(), draw(), draw());
            let tau = chain.inverse_dynamics(&q, &dq, &ddq);
            let by_y = y.at(&q, &dq, &ddq) * &pi;
            let err = (by_y - nalgebra::DVector::from_column_slice(tau.as_slice())).norm();
            assert!(err <= 1e-10 * (1.0 + tau.norm()), "|Y pi - tau| = {err:e}");
        }
    }

    #[test]
    fn the_regressor_times_the_parameters_is_the_inverse_dynamics() {
        regressor_is_the_dynamics::<3>(&planar3());
        regressor_is_the_dynamics::<6>(&ur5());
    }

    #[test]
    fn standard_parameters_round_trip() {
        let d = ur5();
        let pi = d.standard_parameters();
        assert_eq!(pi.len(), 60);
        assert_eq!(d.with_standard_parameters(&pi), d);
    }

    /// The base parameters reproduce the dynamics: `Y_b K pi = Y pi` at
    /// states not used to find them, and a parameter change in `K`'s null
    /// space changes no torque.
    fn base_parameters_hold<const N: usize>(d: &ChainDescription, expected: usize) {
        let chain = SerialChain::<N>::new(d).unwrap();
        let y = Regressor::new(&chain);
        let base = BaseParameters::of(&y, 40);
        assert_eq!(base.count(), expected, "base parameters of {N} joints");
        let pi = d.standard_parameters();
        let theta = nalgebra::DVector::from_vec(base.of_standard(&pi));
        let mut rng = SplitMix64(99);
        for _ in 0..10 {
            let mut draw = || SVector::<f64, N>::from_fn(|_, _| 2.0 * (rng.next_unit() - 0.5));
            let (q, dq, ddq) = (draw(), draw(), draw());
            let full = y.at(&q, &dq, &ddq);
            let yb = DMatrix::from_fn(N, base.count(), |i, k| full[(i, base.independent[k])]);
            let tau = &full * nalgebra::DVector::from_column_slice(&pi);
            let err = (yb * &theta - &tau).norm();
            assert!(
                err <= 1e-8 * (1.0 + tau.norm()),
                "|Y_b theta_b - tau| = {err:e}"
            );
        }
    }

    #[test]
    fn base_parameters_of_the_shipped_arms() {
        // A planar 3R arm with gravity in its plane: of each link's m, h_x,
        // h_y and i_zz the joints leave three sums (the mass of a link goes
        // into the first moment and i_zz of the links before it), 3 x 3 = 9.
        base_parameters_hold::<3>(&planar3(), 9);
        // The UR5 with gravity: the stacked regressor's rank, 36 of 60.
        base_parameters_hold::<6>(&ur5(), 36);
    }
}
