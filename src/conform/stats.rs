//! Small statistics and vector helpers for the checks: percentiles,
//! medians, and the two-joint velocity arithmetic of the torque-effect
//! diagnosis.

/// The `p`-th percentile (0 to 100) of `values` by the nearest-rank rule;
/// `None` if empty. NaN sorts last.
pub(crate) fn percentile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

/// The median (the lower middle of an even count); `None` if empty.
pub(crate) fn median(values: &[f64]) -> Option<f64> {
    percentile(values, 50.0)
}

/// `a . b`.
pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `|a|`.
pub(crate) fn norm(a: [f64; 2]) -> f64 {
    dot(a, a).sqrt()
}

/// `a - b`.
pub(crate) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Whether both entries are finite.
pub(crate) fn finite(a: [f64; 2]) -> bool {
    a.iter().all(|x| x.is_finite())
}

/// The plant's response to torque, from samples of `sign x (dq after -
/// dq before) / |tau|` over single samples under valid commands of torque
/// `sign x |tau| x (1, 1)`: the mean change of joint velocity per sample and
/// per N m along (1, 1). `None` when it cannot be told: fewer than 20
/// samples, a mean of (almost) zero (a plant whose velocity does not respond,
/// like a stand-in without physics), or fewer than 90 % of the samples
/// pointing the same way as the mean.
pub(crate) fn response(samples: &[[f64; 2]]) -> Option<[f64; 2]> {
    if samples.len() < 20 {
        return None;
    }
    let n = samples.len() as f64;
    let mean = samples
        .iter()
        .fold([0.0, 0.0], |m, s| [m[0] + s[0] / n, m[1] + s[1] / n]);
    if !(finite(mean) && norm(mean) > 1e-12) {
        return None;
    }
    let agreeing = samples.iter().filter(|s| dot(**s, mean) > 0.0).count();
    (agreeing as f64 >= 0.9 * n).then_some(mean)
}

/// The torque along (1, 1), N m, that explains the velocity change `delta`
/// over one sample, given the plant's `response` (see [`response`]).
pub(crate) fn equivalent_torque(delta: [f64; 2], response: [f64; 2]) -> f64 {
    dot(delta, response) / dot(response, response)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(50.0));
        assert_eq!(percentile(&v, 99.0), Some(99.0));
        assert_eq!(percentile(&v, 100.0), Some(100.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(
            median(&[f64::INFINITY, 3.0, f64::INFINITY]),
            Some(f64::INFINITY)
        );
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn a_consistent_response_is_found_and_explains_a_torque() {
        let r = [6e-4, 2e-4];
        let samples: Vec<[f64; 2]> = (0..100)
            .map(|i| {
                let noise = if i % 2 == 0 { 1e-6 } else { -1e-6 };
                [r[0] + noise, r[1] - noise]
            })
            .collect();
        let found = response(&samples).expect("consistent");
        assert!((found[0] - r[0]).abs() < 1e-9);
        let delta = [50.0 * r[0], 50.0 * r[1]];
        assert!((equivalent_torque(delta, found) - 50.0).abs() < 1e-3);
    }

    #[test]
    fn no_response_when_the_velocity_does_not_move_or_wanders() {
        assert_eq!(response(&[[0.0, 0.0]; 100]), None);
        assert_eq!(response(&[[1.0, 0.0]; 10]), None);
        let wandering: Vec<[f64; 2]> = (0..100)
            .map(|i| if i % 3 == 0 { [-1.0, 0.0] } else { [1.0, 0.0] })
            .collect();
        assert_eq!(response(&wandering), None);
    }
}
