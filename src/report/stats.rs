//! Small statistics for reports: mean and spread over seeds, moving averages, episodes to a threshold,
//! curves of several seeds on one env-step grid, Student's t intervals of a mean over seeds. (Rates with
//! Wilson intervals are [`crate::rl::eval::Rate`].)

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

/// Values over seeds (one per seed, e.g. a seed's win rate, or the paired difference of two arms' win
/// rates on one seed): their mean, sample standard deviation, standard error of the mean and the
/// two-sided Student's t interval of the mean at `level` (n − 1 degrees of freedom). The seed is the
/// unit that varies here: rounds of one seed share its trained policy, so they are not independent
/// draws, and an interval over pooled rounds understates how far another set of seeds may land.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SeedSpread {
    /// Values (seeds) the spread is over.
    pub seeds: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub sd: f64,
    /// Standard error of the mean, `sd / √n`.
    pub se: f64,
    /// The interval of the mean, `mean ∓ t · se`.
    pub lo: f64,
    pub hi: f64,
}

/// The [`SeedSpread`] of `xs` at `level` (strictly between 0 and 1, e.g. 0.95); `None` for fewer than
/// two values, a value that is not finite, or a level outside that range.
pub fn seed_spread(xs: &[f64], level: f64) -> Option<SeedSpread> {
    if xs.iter().any(|x| !x.is_finite()) || !(level > 0.0 && level < 1.0) {
        return None;
    }
    let (mean, sd) = (mean(xs)?, sample_sd(xs)?);
    let n = xs.len();
    let se = sd / (n as f64).sqrt();
    let t = t_quantile(n, level)?;
    Some(SeedSpread { seeds: n, mean, sd, se, lo: mean - t * se, hi: mean + t * se })
}

/// The number of seeds at which a paired difference of this `mean` and standard deviation `sd` (a
/// [`SeedSpread`]'s) would have a two-sided t interval at `level` that excludes 0: the smallest `n ≥ 2`
/// with `t(n − 1) · sd / √n < |mean|`, looked for up to `max`. A planning figure (the mean and sd of a
/// few seeds are themselves uncertain), not a result. `None` when no `n` up to `max` does it (a zero
/// mean never does), or for a non-finite input or a level outside (0, 1); `Some(2)` for a difference
/// without spread and a mean that is not 0.
pub fn seeds_to_resolve(mean: f64, sd: f64, level: f64, max: usize) -> Option<usize> {
    if !(mean.is_finite() && sd.is_finite() && sd >= 0.0 && level > 0.0 && level < 1.0) || mean == 0.0 {
        return None;
    }
    (2..=max).find(|&n| t_quantile(n, level).unwrap_or(f64::INFINITY) * sd / (n as f64).sqrt() < mean.abs())
}

/// The two-sided Student's t quantile of a mean over `n` values at `level` (n − 1 degrees of freedom):
/// `t` with P(|T| ≤ t) = level; `None` for fewer than two values.
fn t_quantile(n: usize, level: f64) -> Option<f64> {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let df = n.checked_sub(1).filter(|&df| df > 0)? as f64;
    Some(StudentsT::new(0.0, 1.0, df).ok()?.inverse_cdf((1.0 + level) / 2.0))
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

/// Mean of the last `window` values (all of them when there are fewer); `None` for no values. This is
/// the last value of [`moving_average`]: a run's final smoothed return.
pub fn last_window_mean(xs: &[f64], window: usize) -> Option<f64> {
    mean(&xs[xs.len().saturating_sub(window.max(1))..])
}

/// The value at `x` of the step curve through `(xs[i], ys[i])` (`xs` non-decreasing): the `y` of the
/// last point with `xs[i] <= x`; `None` before the first point.
pub fn hold_at(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    let k = xs.partition_point(|&v| v <= x);
    (k > 0).then(|| ys[k - 1])
}

/// Several seeds' curves on one grid: the mean and the min–max band at each grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Grid points (env steps), increasing.
    pub x: Vec<f64>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Curves the band is made of.
    pub seeds: usize,
}

/// The [`Band`] of step curves `(xs, ys)` (each as [`hold_at`] reads it) on `points` evenly spaced grid
/// points over their common span, from the latest first point to the earliest last point, so every seed
/// counts at every grid point. `None` without curves or when the spans do not overlap.
pub fn band(curves: &[(&[f64], &[f64])], points: usize) -> Option<Band> {
    let curves: Vec<_> = curves.iter().filter(|(xs, ys)| !xs.is_empty() && xs.len() == ys.len()).collect();
    let start = curves.iter().map(|(xs, _)| xs[0]).fold(f64::NEG_INFINITY, f64::max);
    let end = curves.iter().map(|(xs, _)| xs[xs.len() - 1]).fold(f64::INFINITY, f64::min);
    if curves.is_empty() || start > end {
        return None;
    }
    let points = if start == end { 1 } else { points.max(2) };
    let mut out =
        Band { x: Vec::new(), mean: Vec::new(), lo: Vec::new(), hi: Vec::new(), seeds: curves.len() };
    for k in 0..points {
        let x = if points == 1 { start } else { start + (end - start) * k as f64 / (points - 1) as f64 };
        let at: Vec<f64> = curves.iter().filter_map(|(xs, ys)| hold_at(xs, ys, x)).collect();
        out.x.push(x);
        out.mean.push(mean(&at).unwrap_or(f64::NAN));
        out.lo.push(at.iter().copied().fold(f64::INFINITY, f64::min));
        out.hi.push(at.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    Some(out)
}

/// The 1-based index of the first episode at which the mean of the last `window` values (a full
/// window) reaches `threshold`; `None` when it never does.
pub fn episodes_to_threshold(xs: &[f64], window: usize, threshold: f64) -> Option<usize> {
    let window = window.max(1);
    let smooth = moving_average(xs, window);
    (window - 1..xs.len()).find(|&i| smooth[i] >= threshold).map(|i| i + 1)
}

/// Interquartile mean: the mean of the middle half of the values' distribution (rliable's IQM). Each of
/// the `n` sorted values holds `1/n` of it, and counts with the part of that share lying between the 25%
/// and 75% points, so it is defined for any `n` (the mean for one or two values). `None` for no values
/// or a value that is not finite.
pub fn iqm(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() || xs.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    // Value i holds the share [i/n, (i+1)/n]; its weight is the part of that within [0.25, 0.75].
    let middle = |q: f64| q.clamp(0.25, 0.75);
    let sum: f64 = sorted
        .iter()
        .enumerate()
        .map(|(i, x)| x * (middle((i as f64 + 1.0) / n) - middle(i as f64 / n)))
        .sum();
    Some(sum / 0.5)
}

/// The `p`-quantile (0..=1) of sorted values, linearly interpolated between neighbours; `None` for none.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let at = p.clamp(0.0, 1.0) * last as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64))
}

/// Resamples of a [`bootstrap_ci`] in reports.
pub const BOOTSTRAP_RESAMPLES: usize = 2_000;

/// Percentile bootstrap interval at `level` (e.g. 0.95) of `stat` over `xs`: `resamples` resamples of
/// `xs` with replacement, drawn by a ChaCha8 generator seeded with `seed` (the same values always give
/// the same interval), and the `(1 − level)/2` and `(1 + level)/2` quantiles of the statistic over them.
/// `None` for no values.
pub fn bootstrap_ci(
    xs: &[f64],
    stat: impl Fn(&[f64]) -> Option<f64>,
    resamples: usize,
    level: f64,
    seed: u64,
) -> Option<(f64, f64)> {
    use rand::{Rng, SeedableRng};
    if xs.is_empty() {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sample = vec![0.0; xs.len()];
    let mut stats: Vec<f64> = Vec::with_capacity(resamples);
    for _ in 0..resamples.max(1) {
        for s in &mut sample {
            *s = xs[rng.random_range(0..xs.len())];
        }
        stats.extend(stat(&sample));
    }
    stats.sort_by(f64::total_cmp);
    Some((quantile_sorted(&stats, (1.0 - level) / 2.0)?, quantile_sorted(&stats, (1.0 + level) / 2.0)?))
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
        assert_eq!(last_window_mean(&xs, 2), Some(7.0));
        assert_eq!(last_window_mean(&xs, 9), Some(4.0));
        assert_eq!(last_window_mean(&[], 2), None);
    }

    /// Student's t quantiles t(0.975; df) from the tables: 12.706 (1), 4.303 (2), 2.262 (9).
    #[test]
    fn seed_spread_is_the_t_interval_of_the_mean() {
        // 0.6 and 0.5: mean 0.55, sd √(2 · 0.05²) = 0.0707, se 0.05, ± 12.706 · 0.05 = 0.6353.
        let s = seed_spread(&[0.6, 0.5], 0.95).unwrap();
        assert_eq!(s.seeds, 2);
        assert!((s.mean - 0.55).abs() < 1e-12 && (s.se - 0.05).abs() < 1e-12, "{s:?}");
        assert!((s.lo - (0.55 - 0.63531)).abs() < 1e-4 && (s.hi - (0.55 + 0.63531)).abs() < 1e-4, "{s:?}");
        // 1, 2, 3: mean 2, sd 1, se 1/√3 = 0.57735, ± 4.303 · 0.57735 = 2.4842.
        let s = seed_spread(&[1.0, 2.0, 3.0], 0.95).unwrap();
        assert!((s.sd - 1.0).abs() < 1e-12 && (s.hi - 4.4842).abs() < 1e-3 && (s.lo + 0.4842).abs() < 1e-3);
        // Ten values 0..9: mean 4.5, sd 3.0277, se 0.95743, ± 2.262 · 0.95743 = 2.1659.
        let xs: Vec<f64> = (0..10).map(f64::from).collect();
        let s = seed_spread(&xs, 0.95).unwrap();
        assert!((s.hi - 6.6659).abs() < 1e-3, "{s:?}");
        let same = seed_spread(&[0.3, 0.3], 0.95).unwrap();
        assert_eq!((same.lo, same.hi, same.sd), (0.3, 0.3, 0.0), "no spread: the interval is the mean");
        assert_eq!(seed_spread(&[0.3], 0.95), None, "one seed has no spread");
        assert_eq!(seed_spread(&[0.3, f64::NAN], 0.95), None);
        assert_eq!(seed_spread(&[0.3, 0.5], 1.0), None, "a level of 1 has no finite interval");
        assert_eq!(seed_spread(&[0.3, 0.5], 0.0), None);
    }

    #[test]
    fn seeds_to_resolve_is_the_first_n_whose_interval_excludes_zero() {
        // Mean 0.05, sd 0.10: n = 18 gives t(17) = 2.1098, 2.1098 · 0.10 / √18 = 0.04973 < 0.05;
        // n = 17 gives t(16) = 2.1199, 2.1199 · 0.10 / √17 = 0.05142 ≥ 0.05.
        assert_eq!(seeds_to_resolve(0.05, 0.10, 0.95, 1000), Some(18));
        assert_eq!(seeds_to_resolve(-0.05, 0.10, 0.95, 1000), Some(18), "the sign does not matter");
        // Mean 1, sd 0.1: n = 2 gives 12.706 · 0.1 / √2 = 0.898 < 1.
        assert_eq!(seeds_to_resolve(1.0, 0.1, 0.95, 1000), Some(2));
        // Mean 0.005, sd 0.1 needs about (1.96 · 0.1 / 0.005)² ≈ 1537 seeds: not within 1000.
        assert_eq!(seeds_to_resolve(0.005, 0.1, 0.95, 1000), None);
        assert_eq!(seeds_to_resolve(0.0, 0.1, 0.95, 1000), None, "a zero mean is never resolved");
        assert_eq!(seeds_to_resolve(0.1, 0.0, 0.95, 1000), Some(2));
        assert_eq!(seeds_to_resolve(f64::NAN, 0.1, 0.95, 1000), None);
        assert_eq!(seeds_to_resolve(0.1, 0.1, 1.0, 1000), None);
    }

    #[test]
    fn band_over_seeds_on_their_common_span() {
        let (xa, ya) = ([10.0, 20.0, 30.0], [1.0, 2.0, 3.0]);
        let (xb, yb) = ([15.0, 25.0, 40.0], [5.0, 6.0, 7.0]);
        assert_eq!(hold_at(&xa, &ya, 9.0), None);
        assert_eq!(hold_at(&xa, &ya, 20.0), Some(2.0));
        assert_eq!(hold_at(&xa, &ya, 29.9), Some(2.0));
        let b = band(&[(&xa, &ya), (&xb, &yb)], 4).unwrap();
        // Common span 15..30: at 15 a holds 1, b holds 5; at 20: 2, 5; at 25: 2, 6; at 30: 3, 6.
        assert_eq!(b.x, [15.0, 20.0, 25.0, 30.0]);
        assert_eq!(b.lo, [1.0, 2.0, 2.0, 3.0]);
        assert_eq!(b.hi, [5.0, 5.0, 6.0, 6.0]);
        assert_eq!(b.mean, [3.0, 3.5, 4.0, 4.5]);
        assert_eq!(b.seeds, 2);
        assert_eq!(band(&[(&[1.0], &[1.0]), (&[2.0], &[2.0])], 4), None, "spans that do not overlap");
        assert_eq!(band(&[], 4), None);
    }

    #[test]
    fn interquartile_mean_and_bootstrap() {
        assert_eq!(iqm(&[4.0, 1.0, 3.0, 2.0]), Some(2.5), "the middle two of four");
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]), Some(4.5), "the middle four of eight");
        assert!((iqm(&[1.0, 2.0, 3.0]).unwrap() - 2.0).abs() < 1e-12, "a third of each outer value's share");
        assert!((iqm(&[1.0, 2.0, 3.0, 4.0, 50.0]).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(iqm(&[1.0, 3.0]), Some(2.0));
        assert_eq!(iqm(&[]), None);
        assert_eq!(quantile_sorted(&[0.0, 10.0], 0.25), Some(2.5));
        let xs = [0.1, 0.4, 0.5, 0.9, 0.3];
        let a = bootstrap_ci(&xs, iqm, 500, 0.95, 7).unwrap();
        assert_eq!(a, bootstrap_ci(&xs, iqm, 500, 0.95, 7).unwrap(), "same seed, same interval");
        assert!(a.0 >= 0.1 && a.1 <= 0.9 && a.0 < iqm(&xs).unwrap() && iqm(&xs).unwrap() < a.1, "{a:?}");
        assert_eq!(bootstrap_ci(&[2.0], iqm, 50, 0.95, 1), Some((2.0, 2.0)));
        assert_eq!(bootstrap_ci(&[], iqm, 50, 0.95, 1), None);
    }
}
