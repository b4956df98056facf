//! The statistics every summary shares: the interquartile mean, the
//! stratified bootstrap, and the phases of a run (its first and final tenth
//! of evaluated iterations, Table 4's window).

use polars::prelude::*;

use crate::error::{Result, Tabled as _};
use crate::recording::tables::summary_columns;
use crate::schema::ITERATION;

/// Resamples of the bootstrap behind Table 4's confidence intervals.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The interquartile mean: the mean of what is left after cutting
/// floor(n / 4) values from each end of the sorted sample (as
/// `scipy.stats.trim_mean(x, 0.25)`, which rliable uses). NaN for an empty sample.
pub fn iqm(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let mid = &v[cut..v.len() - cut];
    if mid.is_empty() {
        return f64::NAN;
    }
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// A percentile confidence interval (level e.g. 0.95) of `stat` by the stratified
/// bootstrap (rliable): each resample draws, within every stratum, as many values
/// as it has, with replacement, and applies `stat` to their union. With one stratum
/// (one Table 4 cell: the seeds of one unit on one experiment) it is the plain
/// bootstrap over seeds. Deterministic given `rng`.
pub fn stratified_bootstrap_ci(
    strata: &[&[f64]],
    stat: impl Fn(&[f64]) -> f64,
    resamples: usize,
    level: f64,
    rng: &mut crate::rng::Rng,
) -> (f64, f64) {
    use rand::Rng as _;
    let total: usize = strata.iter().map(|s| s.len()).sum();
    if total == 0 || resamples == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mut buf = Vec::with_capacity(total);
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            buf.clear();
            for s in strata.iter().filter(|s| !s.is_empty()) {
                for _ in 0..s.len() {
                    buf.push(s[rng.random_range(0..s.len())]);
                }
            }
            stat(&buf)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let i = (p * (resamples - 1) as f64).round() as usize;
        stats[i.min(resamples - 1)]
    };
    let alpha = (1.0 - level) / 2.0;
    (q(alpha), q(1.0 - alpha))
}

/// The plain mean (NaN for an empty sample).
pub fn mean_of(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// A mean as its pages print it: rounded to 12 significant digits, so two
/// summation orders of one set of scores (Table 4 pools the points, the
/// claims' rules average the seeds) give one value and one printed number.
/// The published sets hold 6 significant digits, so nothing is lost.
pub fn denoised(x: f64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        return x;
    }
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// A tenth of each run's evaluated iterations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tenth {
    /// iteration <= 0.1 x the run's last.
    First,
    /// iteration > 0.9 x the run's last (Table 4's window).
    Final,
}

/// The final 10% of each run's evaluated iterations (iteration > 0.9 x the run's
/// last), with the run's last iteration as `last_iteration`.
pub fn final_tenth(df: DataFrame) -> Result<LazyFrame> {
    run_phase(df, Tenth::Final)
}

/// The points of each run in `tenth` of its evaluated iterations, with the
/// run's last iteration as `last_iteration`.
pub fn run_phase(df: DataFrame, tenth: Tenth) -> Result<LazyFrame> {
    let keys = [col("experiment"), col("unit"), col("seed")];
    let df = df.lazy().select(summary_columns()).collect().tabled()?;
    let last = df
        .clone()
        .lazy()
        .group_by(keys.clone())
        .agg([col("iteration").max().alias("last_iteration")]);
    Ok(df
        .lazy()
        .with_column(col(ITERATION).cast(DataType::Float64))
        .join(
            last.select([
                col("experiment").cast(DataType::String),
                col("unit").cast(DataType::String),
                col("seed").cast(DataType::Int64),
                col("last_iteration").cast(DataType::Float64),
            ]),
            keys.clone(),
            keys,
            JoinArgs::new(JoinType::Inner),
        )
        .filter(match tenth {
            Tenth::First => col("iteration").lt_eq(col("last_iteration") * lit(0.1)),
            Tenth::Final => col("iteration").gt(col("last_iteration") * lit(0.9)),
        }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_summation_orders_of_one_mean_print_one_number() {
        // The Complex Matrix STE cell's five seed scores: their mean is
        // 4.9585, summed by seeds 4.958500000000001 and by points 4.9585,
        // which `{:.3}` printed as 4.959 and 4.958.
        let seeds = [
            4.991100000000002,
            4.820399999999998,
            4.988100000000002,
            4.996200000000002,
            4.996700000000001,
        ];
        let by_seeds = mean_of(&seeds);
        assert_ne!(format!("{by_seeds:.3}"), format!("{:.3}", 4.9585_f64));
        assert_eq!(denoised(by_seeds), denoised(4.9585));
        assert_eq!(format!("{:.3}", denoised(by_seeds)), format!("{:.3}", denoised(4.9585)));
        // A real difference at the published sets' 6 significant digits stays.
        assert_ne!(denoised(4.95851), denoised(4.9585));
        assert_eq!(denoised(-33.359), -33.359);
        assert_eq!(denoised(0.0), 0.0);
        assert!(denoised(f64::NAN).is_nan());
    }

    #[test]
    fn iqm_trims_a_quarter_from_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 100.0]), 3.0);
        assert_eq!(iqm(&[4.0, 1.0, 3.0, 2.0, -50.0, 60.0, 5.0, 6.0]), 3.5);
        assert_eq!(iqm(&[7.0]), 7.0);
        assert!(iqm(&[]).is_nan());
    }

    /// The bootstrap interval of the mean contains the sample mean, and shrinks
    /// as seeds grow. To compare like with like, the 50-seed sample is the 5-seed
    /// sample repeated ten times: the same empirical distribution, so the
    /// bootstrap distribution of the mean has sd sigma_hat / sqrt(n) in both and
    /// the widths' ratio is sqrt(10) = 3.16, up to the 5-value bootstrap's
    /// non-normal shape and Monte Carlo error in the quantiles (a few per cent at
    /// 10,000 resamples); we accept 2.6 to 3.8.
    #[test]
    fn bootstrap_intervals_contain_the_mean_and_shrink_with_more_seeds() {
        use rand_distr::{Distribution, StandardNormal};
        let mut draw = crate::rng::rng_from_seed(11);
        let five: Vec<f64> = (0..5).map(|_| StandardNormal.sample(&mut draw)).collect();
        let fifty: Vec<f64> = five.iter().cycle().take(50).copied().collect();
        let mut widths = Vec::new();
        for v in [&five, &fifty] {
            let mut rng = crate::rng::rng_from_seed(3);
            let (lo, hi) = stratified_bootstrap_ci(&[v], mean_of, BOOTSTRAP_RESAMPLES, 0.95, &mut rng);
            let m = mean_of(v);
            assert!(lo <= m && m <= hi, "n={}: {m} not in [{lo}, {hi}]", v.len());
            widths.push(hi - lo);
        }
        let ratio = widths[0] / widths[1];
        assert!((2.6..3.8).contains(&ratio), "{widths:?}: ratio {ratio}");
        // Stratified: resampling within strata keeps each stratum's share, so two
        // constant strata give a zero-width interval at their pooled mean.
        let (a, b) = ([1.0; 3], [5.0; 3]);
        let mut rng = crate::rng::rng_from_seed(4);
        let (lo, hi) = stratified_bootstrap_ci(&[&a, &b], mean_of, 1000, 0.95, &mut rng);
        assert_eq!((lo, hi), (3.0, 3.0));
    }
}
