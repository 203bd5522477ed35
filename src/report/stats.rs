//! Small statistics for reports: mean and spread over seeds, moving averages, episodes to a threshold.
//! (Rates with Wilson intervals are [`crate::rl::eval::Rate`].)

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

#[cfg(test)]
mod tests {
    use super::*;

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
