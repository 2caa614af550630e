//! The dynamics of a [`SerialChain<N>`], `M(q) q'' + C(q, q') q' + g(q) = tau`,
//! by Featherstone's algorithms (*Rigid Body Dynamics Algorithms*,
//! Springer, 2008): the recursive Newton-Euler algorithm for inverse
//! dynamics (section 5.3, table 5.1) and the composite rigid body
//! algorithm for the mass matrix (section 6.2, table 6.2), both in body
//! coordinates with the spatial algebra of [`super::spatial`].
//!
//! Joint limits, damping and friction are not modelled: `tau` is the
//! rigid-body torque alone. Everything here is real-time safe: no
//! allocation, stack only.

use nalgebra::{SMatrix, SVector};

use super::chain::SerialChain;
use super::spatial::{Force, Motion, Placement, RigidInertia};

impl<const N: usize> SerialChain<N> {
    /// The joint-space mass matrix `M(q)` (N x N, symmetric positive
    /// definite) by the composite rigid body algorithm (Featherstone 2008,
    /// section 6.2, table 6.2; eq. 6.24 for `H_ij`): the composite inertias
    /// `I^c_i = I_i + sum_children iX*_j I^c_j jX_i` from the tool back to
    /// the base, then `H_ii = S_i^T I^c_i S_i` and, walking `F = I^c_i S_i`
    /// towards the base, `H_ij = H_ji = F^T S_j`. `O(N^2)`. Real-time safe.
    #[inline]
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.mass_matrix_from(&self.joint_placements(q))
    }

    pub(super) fn mass_matrix_from(&self, local: &[Placement; N]) -> SMatrix<f64, N, N> {
        let mut composite: [RigidInertia; N] = std::array::from_fn(|i| self.bodies[i].inertia);
        for i in (1..N).rev() {
            let moved = local[i].inertia_to_parent(&composite[i]);
            composite[i - 1] += moved;
        }
        let mut h = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            let s_i = self.bodies[i].subspace();
            let mut f = composite[i].apply(&s_i);
            h[(i, i)] = s_i.dot(&f);
            for j in (0..i).rev() {
                f = local[j + 1].force_to_parent(&f);
                let value = self.bodies[j].subspace().dot(&f);
                h[(i, j)] = value;
                h[(j, i)] = value;
            }
        }
        h
    }

    /// Inverse dynamics `tau = M(q) q'' + C(q, q') q' + g(q)` by the
    /// recursive Newton-Euler algorithm (Featherstone 2008, section 5.3,
    /// table 5.1, eqs. 5.7-5.10 in body coordinates). Outward:
    /// `v_i = iX_{i-1} v_{i-1} + S_i q'_i`,
    /// `a_i = iX_{i-1} a_{i-1} + S_i q''_i + v_i x S_i q'_i`, gravity entering
    /// as the base's fictitious acceleration `a_0 = [0; -g]` (section 5.3);
    /// `f_i = I_i a_i + v_i x* I_i v_i`. Inward: `tau_i = S_i^T f_i`,
    /// `f_{i-1} += i-1X*_i f_i`. `O(N)`. Real-time safe.
    #[inline]
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        ddq: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.inverse_dynamics_from(&self.joint_placements(q), dq, ddq)
    }

    /// The bias `C(q, q') q' + g(q)`: [`Self::inverse_dynamics`] (RNEA,
    /// Featherstone 2008, table 5.1) at `q'' = 0` (Pinocchio's
    /// `rnea(q, v, 0)`). Real-time safe.
    #[inline]
    pub fn bias(&self, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> SVector<f64, N> {
        self.inverse_dynamics_from(&self.joint_placements(q), dq, &SVector::zeros())
    }

    /// The gravity torque `g(q)` alone: [`Self::inverse_dynamics`] (RNEA,
    /// Featherstone 2008, table 5.1) at `q' = q'' = 0` (Pinocchio's
    /// `computeGeneralizedGravity`). Real-time safe.
    #[inline]
    pub fn gravity_torque(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        let zero = SVector::zeros();
        self.inverse_dynamics_from(&self.joint_placements(q), &zero, &zero)
    }

    pub(super) fn inverse_dynamics_from(
        &self,
        local: &[Placement; N],
        dq: &SVector<f64, N>,
        ddq: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let mut forces = [Force {
            moment: nalgebra::Vector3::zeros(),
            force: nalgebra::Vector3::zeros(),
        }; N];
        let mut v = Motion::ZERO;
        let mut a = Motion {
            angular: nalgebra::Vector3::zeros(),
            linear: -self.gravity,
        };
        for i in 0..N {
            let body = &self.bodies[i];
            let s = body.subspace();
            let joint_velocity = s.scale(dq[i]);
            v = local[i].motion_to_child(&v) + joint_velocity;
            a = local[i].motion_to_child(&a) + s.scale(ddq[i]) + v.cross_motion(&joint_velocity);
            forces[i] = body.inertia.apply(&a) + v.cross_force(&body.inertia.apply(&v));
        }
        let mut tau = SVector::<f64, N>::zeros();
        for i in (0..N).rev() {
            tau[i] = self.bodies[i].subspace().dot(&forces[i]);
            if i > 0 {
                let to_parent = local[i].force_to_parent(&forces[i]);
                forces[i - 1] += to_parent;
            }
        }
        tau
    }
}

#[cfg(test)]
pub(super) mod tests {
    use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

    use super::super::chain::{ChainDescription, ChainLink, JointKind, SerialChain};
    use super::super::five_bar::{FiveBarDynamics, FiveBarKinematics};
    use super::super::spatial::{Placement, RigidInertia};
    use super::super::{ConstraintKinematics, RobotDynamics};
    use crate::random::SplitMix64;

    /// A planar 2-link arm in the x-y plane (joints about z), gravity along
    /// -y: the textbook closed form (Spong, Hutchinson and Vidyasagar,
    /// *Robot Modeling and Control*, 2006, section 7.4.1).
    pub(in super::super) struct Planar2 {
        pub(in super::super) m: [f64; 2],
        pub(in super::super) l1: f64,
        pub(in super::super) l2: f64,
        pub(in super::super) lc: [f64; 2],
        pub(in super::super) izz: [f64; 2],
        pub(in super::super) g: f64,
    }

    /// Masses and lengths that give the five-bar's eq. (43):
    /// `m2 l1 lc2 = 0.467`, `I2 + m2 lc2^2 = 1.439`,
    /// `I1 + m1 lc1^2 + m2 l1^2 = 1.747`, with `l1 = 0.4`, `l2 = 0.61`.
    pub(in super::super) const FIVE_BAR_AS_SERIAL: Planar2 = Planar2 {
        m: [3.0, 2.0],
        l1: 0.4,
        l2: 0.61,
        lc: [0.2, 0.58375],
        izz: [1.747 - 0.32 - 0.12, 1.439 - 2.0 * 0.58375 * 0.58375],
        g: 9.81,
    };

    impl Planar2 {
        pub(in super::super) fn description(&self) -> ChainDescription {
            let body = |k: usize| {
                // Off-plane inertias that a planar motion never sees.
                let tensor = Matrix3::new(0.01, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.0, self.izz[k]);
                RigidInertia::from_centre_of_mass(
                    self.m[k],
                    Vector3::new(self.lc[k], 0.0, 0.0),
                    tensor,
                )
            };
            let link = |name: &str, x: f64, k: usize| ChainLink {
                name: name.to_owned(),
                kind: JointKind::Revolute,
                origin: Placement::from_translation(Vector3::new(x, 0.0, 0.0)),
                axis: Vector3::z(),
                inertia: body(k),
            };
            ChainDescription {
                links: vec![link("shoulder", 0.0, 0), link("elbow", self.l1, 1)],
                tool: Placement::from_translation(Vector3::new(self.l2, 0.0, 0.0)),
                gravity_m_s2: Vector3::new(0.0, -self.g, 0.0),
            }
        }

        fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
            let ([m1, m2], [lc1, lc2], [i1, i2], l1) = (self.m, self.lc, self.izz, self.l1);
            let c2 = q[1].cos();
            let m11 = i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2);
            let m12 = i2 + m2 * (lc2 * lc2 + l1 * lc2 * c2);
            Matrix2::new(m11, m12, m12, i2 + m2 * lc2 * lc2)
        }

        fn bias(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> Vector2<f64> {
            let ([m1, m2], [lc1, lc2], l1, g) = (self.m, self.lc, self.l1, self.g);
            let h = m2 * l1 * lc2 * q[1].sin();
            let c1 = q[0].cos();
            let c12 = (q[0] + q[1]).cos();
            Vector2::new(
                -h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1])
                    + (m1 * lc1 + m2 * l1) * g * c1
                    + m2 * lc2 * g * c12,
                h * dq[0] * dq[0] + m2 * lc2 * g * c12,
            )
        }
    }

    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-12 * scale.max(1.0)
    }

    #[test]
    fn planar_two_link_arm_matches_its_closed_form() {
        let arm = &FIVE_BAR_AS_SERIAL;
        let chain = SerialChain::<2>::new(&arm.description()).expect("valid");
        let mut rng = SplitMix64(20);
        for _ in 0..500 {
            let q = Vector2::from_fn(|_, _| (rng.next_unit() - 0.5) * 8.0);
            let dq = Vector2::from_fn(|_, _| (rng.next_unit() - 0.5) * 6.0);
            let at = chain.evaluate(&q, &dq);
            let m = arm.mass_matrix(&q);
            assert!(
                (at.mass_matrix - m).amax() < 1e-13,
                "{q} {}",
                at.mass_matrix - m
            );
            assert!((at.bias - arm.bias(&q, &dq)).amax() < 1e-12, "{q} {dq}");
            assert!((at.gravity - arm.bias(&q, &Vector2::zeros())).amax() < 1e-12);
            let (s1, c1) = q[0].sin_cos();
            let (s12, c12) = (q[0] + q[1]).sin_cos();
            let (l1, l2) = (arm.l1, arm.l2);
            let p = Vector3::new(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12, 0.0);
            assert!((at.tool.translation - p).amax() < 1e-15);
            let rz = Matrix3::new(c12, -s12, 0.0, s12, c12, 0.0, 0.0, 0.0, 1.0);
            assert!((at.tool.rotation - rz).amax() < 1e-15);
            let j = SMatrix::<f64, 6, 2>::from_row_slice(&[
                -l1 * s1 - l2 * s12,
                -l2 * s12,
                l1 * c1 + l2 * c12,
                l2 * c12,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                1.0,
                1.0,
            ]);
            assert!((at.jacobian - j).amax() < 1e-15);
            let w = dq[0] + dq[1];
            let acc = [
                -l1 * c1 * dq[0] * dq[0] - l2 * c12 * w * w,
                -l1 * s1 * dq[0] * dq[0] - l2 * s12 * w * w,
            ];
            assert!((at.jacobian_dot_qdot[0] - acc[0]).abs() < 1e-13);
            assert!((at.jacobian_dot_qdot[1] - acc[1]).abs() < 1e-13);
            assert!(at.jacobian_dot_qdot.fixed_rows::<4>(2).amax() < 1e-13);
        }
    }

    /// FACTS.md: the reduced five-bar (eqs. 43-44, absolute angles `theta`)
    /// is the serial arm at `q = (theta1, theta2 - theta1 + pi)`, so
    /// `q = A theta + c` with `A = [1 0; -1 1]`: `M_five = A^T M A`,
    /// `C_five theta' = A^T (C q')`, `x, y` the tool point.
    #[test]
    fn planar_two_link_arm_is_the_paper_five_bar() {
        let mut description = FIVE_BAR_AS_SERIAL.description();
        description.gravity_m_s2 = Vector3::zeros();
        let chain = SerialChain::<2>::new(&description).expect("valid");
        let five = FiveBarDynamics::PAPER;
        let kinematics = FiveBarKinematics::PAPER;
        let a = Matrix2::new(1.0, 0.0, -1.0, 1.0);
        let mut rng = SplitMix64(43);
        for _ in 0..500 {
            let theta = Vector2::from_fn(|_, _| (rng.next_unit() - 0.5) * 8.0);
            let dtheta = Vector2::from_fn(|_, _| (rng.next_unit() - 0.5) * 6.0);
            let q = Vector2::new(theta[0], theta[1] - theta[0] + std::f64::consts::PI);
            let dq = a * dtheta;
            let at = chain.evaluate(&q, &dq);
            let m = a.transpose() * at.mass_matrix * a;
            assert!(
                (m - five.inertia(&theta)).amax() < 1e-12,
                "{m} vs {}",
                five.inertia(&theta)
            );
            let c = a.transpose() * at.bias;
            let expected = five.coriolis(&theta, &dtheta) * dtheta;
            assert!((c - expected).amax() < 1e-12, "{c} vs {expected}");
            let p = kinematics.forward_kinematics(&theta);
            assert!((at.tool.translation.xy() - p).amax() < 1e-12);
            let jx = at.jacobian.fixed_view::<1, 2>(0, 0) * a;
            let jy = at.jacobian.fixed_view::<1, 2>(1, 0) * a;
            assert!((jx - kinematics.constraint_jacobian(&theta)).amax() < 1e-12);
            assert!((jy - kinematics.task_jacobian(&theta)).amax() < 1e-12);
        }
    }

    /// A spatial arm with every feature the loader produces: tilted joint
    /// origins, oblique axes, prismatic joints, off-centre bodies with full
    /// inertia tensors (including a massless body).
    pub(in super::super) fn spatial_arm<const N: usize>(seed: u64) -> SerialChain<N> {
        let mut rng = SplitMix64(seed);
        let mut u = move |lo: f64, hi: f64| lo + (hi - lo) * rng.next_unit();
        let links = (0..N)
            .map(|i| {
                let axis = Vector3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize();
                let origin = Placement::from_xyz_rpy(
                    [u(-0.2, 0.2), u(-0.2, 0.2), u(0.05, 0.4)],
                    [u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0)],
                );
                let a = Matrix3::from_fn(|_, _| u(-0.3, 0.3));
                let tensor = a * a.transpose() + Matrix3::identity() * 0.01;
                let mass = if i == 3 && N > 4 { 0.0 } else { u(0.5, 5.0) };
                let com = Vector3::new(u(-0.1, 0.1), u(-0.1, 0.1), u(0.0, 0.3));
                ChainLink {
                    name: format!("j{i}"),
                    kind: if i == 2 || i == 5 {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    origin,
                    axis,
                    inertia: RigidInertia::from_centre_of_mass(
                        mass,
                        com,
                        if mass == 0.0 {
                            Matrix3::zeros()
                        } else {
                            tensor
                        },
                    ),
                }
            })
            .collect();
        let description = ChainDescription {
            links,
            tool: Placement::from_xyz_rpy([0.02, -0.03, 0.1], [0.3, 0.2, -0.4]),
            gravity_m_s2: Vector3::new(0.4, -0.3, -9.81),
        };
        SerialChain::new(&description).expect("valid")
    }

    fn random_state<const N: usize>(rng: &mut SplitMix64, scale: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| (rng.next_unit() - 0.5) * 2.0 * scale)
    }

    fn check_properties<const N: usize>(seed: u64) {
        let chain = spatial_arm::<N>(seed);
        let mut rng = SplitMix64(seed + 1);
        let h = 1e-6;
        for _ in 0..200 {
            let q = random_state::<N>(&mut rng, 3.0);
            let dq = random_state::<N>(&mut rng, 2.0);
            let ddq = random_state::<N>(&mut rng, 5.0);
            let at = chain.evaluate(&q, &dq);
            let m = at.mass_matrix;
            let scale = m.amax();
            // Property 1: symmetric positive definite.
            assert!((m - m.transpose()).amax() <= 1e-15 * scale);
            let eigen =
                nalgebra::DMatrix::from_column_slice(N, N, m.as_slice()).symmetric_eigenvalues();
            assert!(eigen.min() > 0.0, "M not positive definite: {eigen}");
            // RNEA with q'' against CRBA: M q'' + b = tau.
            let tau = chain.inverse_dynamics(&q, &dq, &ddq);
            let predicted = m * ddq + at.bias;
            for i in 0..N {
                assert!(close(tau[i], predicted[i], tau.amax()), "{tau} {predicted}");
            }
            // One pass equals the separate functions.
            assert_eq!(at.mass_matrix, chain.mass_matrix(&q));
            assert_eq!(at.bias, chain.bias(&q, &dq));
            assert_eq!(at.gravity, chain.gravity_torque(&q));
            assert_eq!(at.tool, chain.tool_placement(&q));
            assert_eq!(at.jacobian, chain.tool_jacobian(&q));
            assert_eq!(at.jacobian_dot_qdot, chain.tool_jacobian_dot_qdot(&q, &dq));
            // Property 2 as a power balance (gravity off):
            // q'^T (C q') = q'^T (dM/dt) q' / 2.
            let no_gravity = chain.with_gravity(Vector3::zeros());
            let coriolis = no_gravity.bias(&q, &dq);
            let m_dot =
                (chain.mass_matrix(&(q + dq * h)) - chain.mass_matrix(&(q - dq * h))) / (2.0 * h);
            let lhs = dq.dot(&coriolis);
            let rhs = 0.5 * dq.dot(&(m_dot * dq));
            assert!((lhs - rhs).abs() < 1e-6 * lhs.abs().max(1.0), "{lhs} {rhs}");
            // The Jacobian differentiates the tool pose along q'.
            let ahead = chain.tool_placement(&(q + dq * h));
            let behind = chain.tool_placement(&(q - dq * h));
            let v = (ahead.translation - behind.translation) / (2.0 * h);
            let r_dot = (ahead.rotation - behind.rotation) / (2.0 * h);
            let w_skew = r_dot * at.tool.rotation.transpose();
            let w = Vector3::new(w_skew[(2, 1)], w_skew[(0, 2)], w_skew[(1, 0)]);
            let twist = at.jacobian * dq;
            assert!((twist.fixed_rows::<3>(0) - v).amax() < 1e-6 * v.amax().max(1.0));
            assert!((twist.fixed_rows::<3>(3) - w).amax() < 1e-6 * w.amax().max(1.0));
            // J' q' differentiates J q' along the motion with q'' = 0.
            let j_dot = (chain.tool_jacobian(&(q + dq * h)) - chain.tool_jacobian(&(q - dq * h)))
                / (2.0 * h);
            let expected = j_dot * dq;
            let err = (at.jacobian_dot_qdot - expected).amax();
            assert!(err < 1e-5 * expected.amax().max(1.0), "{err}");
            // Gravity alone is inverse dynamics at rest.
            let rest = chain.inverse_dynamics(&q, &SVector::zeros(), &SVector::zeros());
            assert_eq!(rest, at.gravity);
        }
    }

    #[test]
    fn mass_matrix_is_spd_and_rnea_agrees_with_crba_and_jacobians_with_motion() {
        check_properties::<2>(2);
        check_properties::<3>(3);
        check_properties::<4>(4);
        check_properties::<5>(5);
        check_properties::<6>(6);
        check_properties::<7>(7);
    }
}
