//! Statistics shared by the study, the benches and the detector: mean and
//! standard deviation, the interpolated quantile and median, and the
//! nearest-rank percentile.

/// Population mean and standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// The `q` quantile (0..1) of sorted values, linearly interpolated between
/// neighbours (numpy's and matplotlib's default); NaN for none.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else {
        return f64::NAN;
    };
    let rank = q.clamp(0.0, 1.0) * last as f64;
    let i = rank.floor() as usize;
    let j = (i + 1).min(last);
    sorted[i] + (rank - i as f64) * (sorted[j] - sorted[i])
}

/// The median of finite values (NaN for none).
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.5)
}

/// A float a nearest-rank percentile can be taken of, ranked in its own precision.
pub trait Sample: Copy {
    const NAN: Self;
    /// round(`last` * `q`): the rank of the `q` percentile among `last` + 1 values.
    fn nearest_rank(last: usize, q: Self) -> usize;
}

impl Sample for f64 {
    const NAN: f64 = f64::NAN;
    fn nearest_rank(last: usize, q: f64) -> usize {
        (last as f64 * q).round() as usize
    }
}

impl Sample for f32 {
    const NAN: f32 = f32::NAN;
    fn nearest_rank(last: usize, q: f32) -> usize {
        (last as f32 * q).round() as usize
    }
}

/// The `q` percentile (0..1) of sorted values by nearest rank: the value at
/// rank round((n - 1) q), no interpolation (the benches' and the detector's);
/// NaN for none.
pub fn percentile<T: Sample>(sorted: &[T], q: T) -> T {
    match sorted.len().checked_sub(1) {
        Some(last) => sorted
            .get(T::nearest_rank(last, q))
            .copied()
            .unwrap_or(T::NAN),
        None => T::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_rank_percentile_takes_a_value_and_the_quantile_interpolates() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 0.5), 3.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(median(&[4.0, f64::NAN, 1.0, 3.0, 2.0]), 2.5);
        assert!(percentile::<f64>(&[], 0.5).is_nan());
        assert_eq!(percentile(&[1.0f32, 2.0, 3.0], 0.5), 2.0);
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 1.0));
    }
}
