//! Small statistics for reports: mean and spread over seeds, moving averages, Wilson intervals.

/// Arithmetic mean; `None` for no values.
pub fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Sample standard deviation (n − 1); `None` for fewer than two values.
pub fn sample_sd(xs: &[f64]) -> Option<f64> {
    if xs.len() < 2 {
        return None;
    }
    let m = mean(xs)?;
    Some((xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt())
}

/// Trailing moving average over `window` values; element `i` averages `xs[i+1-window..=i]`
/// (fewer at the start).
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for (i, x) in xs.iter().enumerate() {
        sum += x;
        if i >= window {
            sum -= xs[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

/// The 1-based index of the first episode at which the mean of the last `window` values (a full
/// window) reaches `threshold`; `None` when it never does.
pub fn episodes_to_threshold(xs: &[f64], window: usize, threshold: f64) -> Option<usize> {
    let window = window.max(1);
    let smooth = moving_average(xs, window);
    (window - 1..xs.len()).find(|&i| smooth[i] >= threshold).map(|i| i + 1)
}

/// 95% Wilson score interval for `successes` out of `n` trials: `(low, high)`; `(0, 1)` for `n = 0`.
pub fn wilson_interval(successes: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    const Z: f64 = 1.959_963_984_540_054;
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = Z * Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_hand_computation() {
        // 8 of 10: p = 0.8, z² = 3.8415; centre = (0.8 + 0.19207)/1.38415 = 0.71673;
        // half = 1.96/1.38415 · sqrt(0.016 + 0.0096037) = 0.22657.
        let (lo, hi) = wilson_interval(8, 10);
        assert!((lo - 0.4902).abs() < 1e-3, "{lo}");
        assert!((hi - 0.9433).abs() < 1e-3, "{hi}");
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
        let (lo, hi) = wilson_interval(0, 20);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-3, "{hi}");
    }

    #[test]
    fn moving_average_and_threshold() {
        let xs = [0.0, 2.0, 4.0, 6.0, 8.0];
        assert_eq!(moving_average(&xs, 2), [0.0, 1.0, 3.0, 5.0, 7.0]);
        assert_eq!(episodes_to_threshold(&xs, 2, 3.0), Some(3));
        assert_eq!(episodes_to_threshold(&xs, 2, 9.0), None);
        assert_eq!(sample_sd(&[1.0, 3.0]), Some(2f64.sqrt()));
        assert_eq!(sample_sd(&[1.0]), None);
    }
}
