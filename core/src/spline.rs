//! A natural cubic spline through waypoints `(t_i, y_i)`: position,
//! velocity and acceleration continuous at every knot (C2), zero
//! acceleration at both ends, held at the last waypoint after it and at
//! the first before it. Built once (it solves a tridiagonal system);
//! evaluated without allocation.

/// Why waypoints cannot make a spline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplineError {
    /// Fewer than two waypoints.
    #[error("at least 2 waypoints are needed, found {0}")]
    TooFew(usize),
    /// Times not strictly increasing, or a value not finite.
    #[error("waypoint {index} ({t}, {y}): times must increase strictly and values be finite")]
    Bad {
        /// 0-based index.
        index: usize,
        /// Its time.
        t: f64,
        /// Its value.
        y: f64,
    },
}

/// A natural cubic spline (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl CubicSpline {
    /// The spline through `points`, `(t, y)` in time order.
    pub fn new(points: &[(f64, f64)]) -> Result<Self, SplineError> {
        let n = points.len();
        if n < 2 {
            return Err(SplineError::TooFew(n));
        }
        for (i, &(t, y)) in points.iter().enumerate() {
            let increasing = i == 0 || t > points[i - 1].0;
            if !(t.is_finite() && y.is_finite() && increasing) {
                return Err(SplineError::Bad { index: i, t, y });
            }
        }
        let t: Vec<f64> = points.iter().map(|p| p.0).collect();
        let y: Vec<f64> = points.iter().map(|p| p.1).collect();
        // Natural spline: m_0 = m_{n-1} = 0; for the interior knots
        // h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = 6 (slope_i - slope_{i-1}),
        // solved by the Thomas algorithm.
        let mut m = vec![0.0; n];
        if n > 2 {
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
            let k = n - 2;
            let mut diag = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            for j in 0..k {
                let i = j + 1;
                diag[j] = 2.0 * (h[i - 1] + h[i]);
                rhs[j] = 6.0 * (slope[i] - slope[i - 1]);
            }
            for j in 1..k {
                let w = h[j] / diag[j - 1];
                diag[j] -= w * h[j];
                rhs[j] -= w * rhs[j - 1];
            }
            for j in (0..k).rev() {
                let upper = if j + 1 < k { h[j + 1] * m[j + 2] } else { 0.0 };
                m[j + 1] = (rhs[j] - upper) / diag[j];
            }
        }
        Ok(Self { t, y, m })
    }

    /// The last knot's time, s: the spline is held from there on.
    pub fn end_s(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    /// `(y, y', y'')` at `t`. Real-time safe (no allocation; a binary
    /// search over the knots).
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if t <= self.t[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if t >= self.t[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        // The interval [t_i, t_i+1] holding t.
        let i = self.t.partition_point(|&k| k <= t) - 1;
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - t) / h, (t - self.t[i]) / h);
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let y = a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dy = (self.y[i + 1] - self.y[i]) / h - (3.0 * a * a - 1.0) * h * m0 / 6.0
            + (3.0 * b * b - 1.0) * h * m1 / 6.0;
        let ddy = a * m0 + b * m1;
        (y, dy, ddy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const POINTS: [(f64, f64); 5] = [
        (0.0, 0.35),
        (1.0, 0.4),
        (2.5, 0.3),
        (3.0, 0.32),
        (5.0, 0.35),
    ];

    #[test]
    fn it_passes_through_every_waypoint() {
        let s = CubicSpline::new(&POINTS).expect("spline");
        for &(t, y) in &POINTS {
            assert!((s.eval(t).0 - y).abs() < 1e-12, "at {t}");
        }
    }

    #[test]
    fn position_velocity_and_acceleration_are_continuous_at_the_knots() {
        let s = CubicSpline::new(&POINTS).expect("spline");
        let eps = 1e-9;
        for &(t, _) in &POINTS[1..POINTS.len() - 1] {
            let (l, r) = (s.eval(t - eps), s.eval(t + eps));
            assert!((l.0 - r.0).abs() < 1e-8, "y at {t}");
            assert!((l.1 - r.1).abs() < 1e-6, "y' at {t}: {} vs {}", l.1, r.1);
            assert!((l.2 - r.2).abs() < 1e-4, "y'' at {t}: {} vs {}", l.2, r.2);
        }
        // Natural ends.
        assert!(s.eval(1e-12).2.abs() < 1e-6);
    }

    #[test]
    fn the_derivatives_are_those_of_the_position() {
        let s = CubicSpline::new(&POINTS).expect("spline");
        let h = 1e-6;
        for t in [0.3, 1.7, 2.9, 4.2] {
            let fd1 = (s.eval(t + h).0 - s.eval(t - h).0) / (2.0 * h);
            let fd2 = (s.eval(t + h).1 - s.eval(t - h).1) / (2.0 * h);
            assert!((fd1 - s.eval(t).1).abs() < 1e-6, "y' at {t}");
            assert!((fd2 - s.eval(t).2).abs() < 1e-5, "y'' at {t}");
        }
    }

    #[test]
    fn bad_waypoints_are_refused() {
        assert_eq!(CubicSpline::new(&[(0.0, 1.0)]), Err(SplineError::TooFew(1)));
        assert!(CubicSpline::new(&[(0.0, 1.0), (0.0, 2.0)]).is_err());
        assert!(CubicSpline::new(&[(0.0, 1.0), (1.0, f64::NAN)]).is_err());
    }
}
