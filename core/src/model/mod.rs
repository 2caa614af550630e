//! Robots behind traits: rigid-body dynamics and constraint kinematics
//! (eqs. 1-9 of the paper).
//!
//! A constrained robot has `N` joints, `M` independent holonomic constraints
//! and `P = N - M` free task coordinates. Stable Rust cannot write `N - M` as a
//! type-level expression, so `P` is a third const parameter and each
//! implementation asserts `N == M + P` at compile time.
//!
//! The dynamics (`M`, `C`, `g`) and the kinematics (`Phi`, `J`, `Psi`, `P`)
//! are separate traits on purpose: the plant integrates the *true* dynamics,
//! while the controller evaluates a *nominal* dynamics model with the same
//! (exactly known) kinematics, and the two must never be confused.
//!
//! ```text
//! five_bar   the paper's robot: closed form (eqs. 43-48)
//! spatial    6D vectors, placements and inertias (Featherstone 2008, ch. 2)
//! chain      SerialChain<N>: a serial arm's kinematics; AnyChain picks N at load
//! dynamics   its mass matrix (CRBA) and inverse dynamics (RNEA)
//! regressor  the dynamics linear in the bodies' inertial parameters; base parameters
//! constrained_arm  a chain pressing its tool on a plane: Phi, Psi, J, P, rates, IK (eqs. 2-9)
//! surface    the plane pressed on ([surface]) and the force's sign rule
//! urdf       (feature `urdf`) the chain from a URDF file
//! ```

pub mod chain;
pub mod constrained_arm;
pub mod dynamics;
pub mod five_bar;
pub mod regressor;
pub mod spatial;
pub mod surface;
#[cfg(feature = "urdf")]
pub mod urdf;

use nalgebra::{SMatrix, SVector};

/// The sines and cosines of one configuration's joint angles, computed once
/// and shared by every term that needs them (the `*_trig` methods of the
/// traits below): an integrator stage evaluates `M`, `C`, `J`, `dJ/dt`
/// and the kinematics at the same `q`. Real-time safe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTrig<const N: usize> {
    /// `sin q_i`.
    pub sin: SVector<f64, N>,
    /// `cos q_i`.
    pub cos: SVector<f64, N>,
}

impl<const N: usize> JointTrig<N> {
    /// The sines and cosines of `q`.
    #[inline]
    pub fn of(q: &SVector<f64, N>) -> Self {
        let mut sin = SVector::<f64, N>::zeros();
        let mut cos = SVector::<f64, N>::zeros();
        for i in 0..N {
            (sin[i], cos[i]) = q[i].sin_cos();
        }
        Self { sin, cos }
    }
}

/// Rigid-body dynamics of an `N`-joint manipulator, eq. (1):
/// `M(q) q'' + C(q, q') q' + g(q) = f + u`.
pub trait RobotDynamics<const N: usize> {
    /// Inertia matrix `M(q)` in kg m^2 (Property 1: symmetric positive definite).
    fn inertia(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N>;

    /// Coriolis and centrifugal matrix `C(q, q')` in kg m^2/s, defined so that
    /// `C q'` is the Coriolis torque (Property 2 holds when `C` is built from
    /// the Christoffel symbols of `M`).
    fn coriolis(&self, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> SMatrix<f64, N, N>;

    /// Gravity torque `g(q)` in N m.
    fn gravity(&self, q: &SVector<f64, N>) -> SVector<f64, N>;

    /// Time derivative of the inertia matrix, `dM/dt = sum_k dM/dq_k q'_k`.
    /// Needed by the Property 2 check and by nothing on the control path.
    fn inertia_dot(&self, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> SMatrix<f64, N, N>;

    /// `M(q)` from the configuration's precomputed trigonometry; by default
    /// [`Self::inertia`]. A robot overrides it to share `t`.
    #[inline]
    fn inertia_trig(&self, q: &SVector<f64, N>, t: &JointTrig<N>) -> SMatrix<f64, N, N> {
        let _ = t;
        self.inertia(q)
    }

    /// `C(q, q')` from the precomputed trigonometry; by default
    /// [`Self::coriolis`].
    #[inline]
    fn coriolis_trig(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> SMatrix<f64, N, N> {
        let _ = t;
        self.coriolis(q, dq)
    }

    /// `M`, `C` and `g` at `(q, q')` at once, what the law's reduced
    /// dynamics needs each sample (eqs. 14-18); by default one call each
    /// of [`Self::inertia_trig`], [`Self::coriolis_trig`] and
    /// [`Self::gravity`]. A robot whose terms share one pass (a serial
    /// chain's placements) overrides it.
    #[inline]
    fn terms(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> DynamicsTerms<N> {
        DynamicsTerms {
            mass: self.inertia_trig(q, t),
            coriolis: self.coriolis_trig(q, dq, t),
            gravity: self.gravity(q),
        }
    }

    /// `M`, `g` and `C(q, q') v` without the matrix `C`, for a robot that
    /// computes the product for less than the matrix (a serial chain: two
    /// passes of Newton-Euler); `None` (the default): the law uses
    /// [`Self::terms`] and the matrix, as for the five-bar.
    #[inline]
    fn product_terms(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        v: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> Option<ProductTerms<N>> {
        let _ = (q, dq, v, t);
        None
    }
}

/// `M(q)`, `g(q)` and one product `C(q, q') v` at one state, as
/// [`RobotDynamics::product_terms`] returns them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProductTerms<const N: usize> {
    /// `M(q)`, eq. (1).
    pub mass: SMatrix<f64, N, N>,
    /// `C(q, q') v`, eq. (1)'s Coriolis matrix times the given vector.
    pub coriolis_times_v: SVector<f64, N>,
    /// `g(q)`, eq. (1).
    pub gravity: SVector<f64, N>,
}

/// Every kinematic quantity of the task coordinates at one state `(q, q')`
/// (eqs. 4-9), as [`ConstraintKinematics::task_kinematics`] returns them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskKinematics<const N: usize, const M: usize, const P: usize> {
    /// `r_f = Theta(q)`, eq. (4).
    pub r_f: SVector<f64, M>,
    /// `r_p = Psi(h(q))`, eq. (7).
    pub r_p: SVector<f64, P>,
    /// `J = dTheta/dq`, eq. (5).
    pub j: SMatrix<f64, M, N>,
    /// `P = dPsi/dq`, eq. (9).
    pub p: SMatrix<f64, P, N>,
    /// `dJ/dt` along `q'`.
    pub j_dot: SMatrix<f64, M, N>,
    /// `dP/dt` along `q'`.
    pub p_dot: SMatrix<f64, P, N>,
}

/// `M(q)`, `C(q, q')` and `g(q)` at one state, as
/// [`RobotDynamics::terms`] returns them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsTerms<const N: usize> {
    /// `M(q)`, eq. (1).
    pub mass: SMatrix<f64, N, N>,
    /// `C(q, q')`, eq. (1).
    pub coriolis: SMatrix<f64, N, N>,
    /// `g(q)`, eq. (1).
    pub gravity: SVector<f64, N>,
}

/// Holonomic constraint and task coordinates of a robot in contact,
/// eqs. (2)-(9): `r = [r_f; r_p] = [Phi(h(q)); Psi(h(q))]`.
pub trait ConstraintKinematics<const N: usize, const M: usize, const P: usize> {
    /// End-effector position `p = h(q)` in metres, eq. (3).
    fn forward_kinematics(&self, q: &SVector<f64, N>) -> SVector<f64, N>;

    /// Constraint value `r_f = Theta(q) = Phi(h(q))` in metres, eq. (4); zero on
    /// the surface.
    fn constraint(&self, q: &SVector<f64, N>) -> SVector<f64, M>;

    /// Constraint Jacobian `J(q) = dTheta/dq`, eq. (5).
    fn constraint_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, M, N>;

    /// Its time derivative `dJ/dt` along `q'`.
    fn constraint_jacobian_dot(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
    ) -> SMatrix<f64, M, N>;

    /// Free task coordinates `r_p = Psi(h(q))` in metres, eq. (7).
    fn task_position(&self, q: &SVector<f64, N>) -> SVector<f64, P>;

    /// Task Jacobian `P(q) = dPsi/dq`, eq. (9).
    fn task_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, P, N>;

    /// Its time derivative `dP/dt` along `q'`.
    fn task_jacobian_dot(&self, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> SMatrix<f64, P, N>;

    /// A joint configuration with `Theta(q) = 0` and `Psi(h(q)) = r_p`, or
    /// `None` when the point is out of reach or singular.
    fn inverse_kinematics_on_constraint(&self, r_p: &SVector<f64, P>) -> Option<SVector<f64, N>>;

    /// `Theta(q)` from the precomputed trigonometry; by default
    /// [`Self::constraint`].
    #[inline]
    fn constraint_trig(&self, q: &SVector<f64, N>, t: &JointTrig<N>) -> SVector<f64, M> {
        let _ = t;
        self.constraint(q)
    }

    /// `J(q)` from the precomputed trigonometry; by default
    /// [`Self::constraint_jacobian`].
    #[inline]
    fn constraint_jacobian_trig(
        &self,
        q: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> SMatrix<f64, M, N> {
        let _ = t;
        self.constraint_jacobian(q)
    }

    /// `Psi(h(q))` from the precomputed trigonometry; by default
    /// [`Self::task_position`].
    #[inline]
    fn task_position_trig(&self, q: &SVector<f64, N>, t: &JointTrig<N>) -> SVector<f64, P> {
        let _ = t;
        self.task_position(q)
    }

    /// `P(q)` from the precomputed trigonometry; by default
    /// [`Self::task_jacobian`].
    #[inline]
    fn task_jacobian_trig(&self, q: &SVector<f64, N>, t: &JointTrig<N>) -> SMatrix<f64, P, N> {
        let _ = t;
        self.task_jacobian(q)
    }

    /// `dP/dt` from the precomputed trigonometry; by default
    /// [`Self::task_jacobian_dot`].
    #[inline]
    fn task_jacobian_dot_trig(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> SMatrix<f64, P, N> {
        let _ = t;
        self.task_jacobian_dot(q, dq)
    }

    /// `dJ/dt` from the precomputed trigonometry; by default
    /// [`Self::constraint_jacobian_dot`].
    #[inline]
    fn constraint_jacobian_dot_trig(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> SMatrix<f64, M, N> {
        let _ = t;
        self.constraint_jacobian_dot(q, dq)
    }

    /// Every quantity of [`TaskKinematics`] at `(q, q')`, what the law's
    /// task frame needs each sample (eqs. 4-9); by default from the
    /// `*_trig` methods above, one call each. A robot whose quantities
    /// share one pass of its kinematics (a serial chain) overrides it.
    #[inline]
    fn task_kinematics(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        t: &JointTrig<N>,
    ) -> TaskKinematics<N, M, P> {
        TaskKinematics {
            j: self.constraint_jacobian_trig(q, t),
            p: self.task_jacobian_trig(q, t),
            j_dot: self.constraint_jacobian_dot_trig(q, dq, t),
            p_dot: self.task_jacobian_dot_trig(q, dq, t),
            r_f: self.constraint_trig(q, t),
            r_p: self.task_position_trig(q, t),
        }
    }
}

/// Inverse of a small square matrix by Gauss-Jordan elimination with partial
/// pivoting, generic over the size without nalgebra's `DimMin` bounds.
///
/// Returns `None` when an entry is not finite or a pivot falls below
/// `1e-12` times the largest entry (numerically singular). Real-time safe:
/// stack only, `O(N^3)` flops.
pub fn invert<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    invert_with_determinant(a).map(|(inv, _)| inv)
}

/// [`invert`] and the determinant of `a` from the same elimination: the
/// product of the pivots, negated once per row swap (the determinant of
/// an LU factorisation with partial pivoting; Golub and Van Loan,
/// *Matrix Computations*, 2013, section 3.4). `None` where [`invert`]
/// refuses. Real-time safe: stack only, `O(N^3)` flops.
pub fn invert_with_determinant<const N: usize>(
    a: &SMatrix<f64, N, N>,
) -> Option<(SMatrix<f64, N, N>, f64)> {
    let scale = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    let tolerance = 1e-12 * scale;
    let mut lhs = *a;
    let mut inv = SMatrix::<f64, N, N>::identity();
    let mut det = 1.0;
    for col in 0..N {
        let mut pivot = col;
        for row in col + 1..N {
            if lhs[(row, col)].abs() > lhs[(pivot, col)].abs() {
                pivot = row;
            }
        }
        let p = lhs[(pivot, col)];
        if p.abs() < tolerance {
            return None;
        }
        if pivot != col {
            lhs.swap_rows(pivot, col);
            inv.swap_rows(pivot, col);
            det = -det;
        }
        det *= p;
        let scale = 1.0 / p;
        for j in 0..N {
            lhs[(col, j)] *= scale;
            inv[(col, j)] *= scale;
        }
        for row in 0..N {
            if row != col {
                let factor = lhs[(row, col)];
                if factor != 0.0 {
                    for j in 0..N {
                        lhs[(row, j)] -= factor * lhs[(col, j)];
                        inv[(row, j)] -= factor * inv[(col, j)];
                    }
                }
            }
        }
    }
    inv.iter().all(|x| x.is_finite()).then_some((inv, det))
}

/// Determinant of a small square matrix by Gaussian elimination with
/// partial pivoting (no nalgebra `DimMin` bounds). Real-time safe.
pub fn determinant<const N: usize>(a: &SMatrix<f64, N, N>) -> f64 {
    let mut m = *a;
    let mut det = 1.0;
    for col in 0..N {
        let mut pivot = col;
        for row in col + 1..N {
            if m[(row, col)].abs() > m[(pivot, col)].abs() {
                pivot = row;
            }
        }
        let p = m[(pivot, col)];
        if p == 0.0 {
            return 0.0;
        }
        if pivot != col {
            m.swap_rows(pivot, col);
            det = -det;
        }
        det *= p;
        for row in col + 1..N {
            let factor = m[(row, col)] / p;
            for j in col..N {
                m[(row, j)] -= factor * m[(col, j)];
            }
        }
    }
    det
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn determinant_matches_nalgebra() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, 0.0, 3.0, 4.0, 1.0, 0.0);
        assert!((determinant(&a) - a.determinant()).abs() < 1e-12);
        assert_eq!(determinant(&Matrix3::<f64>::zeros()), 0.0);
    }

    #[test]
    fn invert_matches_nalgebra_on_a_pivoting_case() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, 0.0, 3.0, 4.0, 1.0, 0.0);
        let ours = invert(&a).expect("invertible");
        let theirs = a.try_inverse().expect("invertible");
        assert!((ours - theirs).norm() < 1e-12);
    }

    #[test]
    fn the_inversions_determinant_is_the_eliminations() {
        let mut rng = crate::random::SplitMix64(7);
        for _ in 0..200 {
            let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| rng.next_unit() - 0.5);
            let (inv, det) = invert_with_determinant(&a).expect("invertible");
            assert_eq!(inv, invert(&a).unwrap());
            let reference = determinant(&a);
            assert!(
                (det - reference).abs() <= 1e-12 * reference.abs().max(1e-3),
                "{det} {reference}"
            );
        }
    }

    #[test]
    fn invert_refuses_a_singular_matrix() {
        let a = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0);
        assert!(invert(&a).is_none());
    }
}
