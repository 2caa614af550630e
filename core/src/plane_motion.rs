//! The desired motion of a URDF arm on its surface: the first free
//! coordinates along `[trajectory]`'s path, every other one held, and the
//! force profile. Both the in-process simulator and the controller daemon
//! run it, so their desired values are the same numbers.

use nalgebra::SVector;

use crate::trajectory::{Desired, PathShape, SineTrajectory};

/// What gives the desired values of `P` free task coordinates and one
/// contact force at an instant: the five-bar's [`SineTrajectory`] (`P =
/// 1`) or a URDF arm's [`PlaneMotion`].
pub trait DesiredMotion<const P: usize> {
    /// The desired position, velocity, acceleration and force at `t_s`.
    /// Allocation-free.
    fn at(&self, t_s: f64) -> Desired<P, 1>;
}

impl DesiredMotion<1> for SineTrajectory {
    fn at(&self, t_s: f64) -> Desired<1, 1> {
        SineTrajectory::at(self, t_s)
    }
}

/// The desired motion on the plane, about `start` (the free coordinates
/// where the robot starts):
///
/// - `path = "sine"`: `r_pd,1(t) = start_1 - amplitude sin(2 pi f t)`, the
///   paper's sine (eq. 55) about the start;
/// - `path = "circle"` (`P >= 2`): a circle of radius `amplitude` through
///   the start, counter-clockwise in the first two free coordinates,
///   `r_pd,1 = start_1 - a + a cos(2 pi f t)`, `r_pd,2 = start_2 + a sin(2
///   pi f t)`;
/// - waypoints: each column's spline is the displacement from the start of
///   one free coordinate, `r_pd_m` the first, `r_pd_2` the second and so
///   on (`offset_m` is not read).
///
/// Every other free coordinate (the orientation) is held at its start, and
/// `lambda_d` is the force profile of the trajectory, positive pressing
/// (docs/CONTRACT.md).
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneMotion<const P: usize> {
    /// The free coordinates at the start (m, and rad for angles).
    pub start: SVector<f64, P>,
    /// `[trajectory]`: the path, `amplitude_m` (the sine's amplitude or the
    /// circle's radius, m), `frequency_hz`, the force profile and the
    /// waypoints.
    pub trajectory: SineTrajectory,
}

impl<const P: usize> DesiredMotion<P> for PlaneMotion<P> {
    fn at(&self, t_s: f64) -> Desired<P, 1> {
        let t = &self.trajectory;
        let w = 2.0 * std::f64::consts::PI * t.frequency_hz;
        let a = t.amplitude_m;
        let (sin, cos) = (w * t_s).sin_cos();
        let mut d = Desired {
            r_pd: self.start,
            dr_pd: SVector::zeros(),
            ddr_pd: SVector::zeros(),
            lambda_d: SVector::repeat(t.force_at(t_s)),
        };
        if let Some(spline) = &t.waypoints {
            let (r, dr, ddr) = spline.eval(t_s);
            d.r_pd[0] += r;
            d.dr_pd[0] = dr;
            d.ddr_pd[0] = ddr;
            for (i, spline) in t
                .waypoints_more
                .iter()
                .enumerate()
                .take(P.saturating_sub(1))
            {
                let (r, dr, ddr) = spline.eval(t_s);
                d.r_pd[i + 1] += r;
                d.dr_pd[i + 1] = dr;
                d.ddr_pd[i + 1] = ddr;
            }
            return d;
        }
        match t.path {
            PathShape::Sine => {
                d.r_pd[0] -= a * sin;
                d.dr_pd[0] = -a * w * cos;
                d.ddr_pd[0] = a * w * w * sin;
            }
            PathShape::Circle if P >= 2 => {
                d.r_pd[0] += a * (cos - 1.0);
                d.dr_pd[0] = -a * w * sin;
                d.ddr_pd[0] = -a * w * w * cos;
                d.r_pd[1] += a * sin;
                d.dr_pd[1] = a * w * cos;
                d.ddr_pd[1] = -a * w * w * sin;
            }
            PathShape::Circle => {}
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_circle_starts_at_the_start_and_is_a_circle() {
        let m = PlaneMotion::<3> {
            start: SVector::<f64, 3>::new(0.5, -0.25, 1.0),
            trajectory: SineTrajectory {
                path: PathShape::Circle,
                amplitude_m: 0.05,
                ..SineTrajectory::default()
            },
        };
        let d0 = m.at(0.0);
        assert_eq!(d0.r_pd, m.start);
        for k in 0..40 {
            let d = m.at(0.1 * k as f64);
            let centre = SVector::<f64, 2>::new(0.45, -0.25);
            let r = (d.r_pd.fixed_rows::<2>(0) - centre).norm();
            assert!((r - 0.05).abs() < 1e-12, "radius {r}");
            assert_eq!(d.r_pd[2], 1.0, "the orientation is held");
            assert_eq!(d.lambda_d[0], 10.0);
        }
    }

    #[test]
    fn the_sine_is_the_paper_s_about_the_start() {
        let m = PlaneMotion::<1> {
            start: SVector::<f64, 1>::new(0.3),
            trajectory: SineTrajectory::default(),
        };
        let d = m.at(1.0);
        // sin(pi/2) = 1: 0.3 - 0.25.
        assert!((d.r_pd[0] - 0.05).abs() < 1e-15);
    }
}
