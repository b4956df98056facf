//! Why the units differ, as Table 4's Markdown shows it (issue 15, items 1
//! and 2): per experiment and unit, the train/eval gap (the greedy return
//! with the units in training mode beside the evaluation-mode return) and the
//! gradient diagnostics ([`crate::communication::diagnostics`]) early and late in training.
//!
//! Every run's diagnostics are summarised by their median over the run's
//! first 10% of evaluated iterations and over its final 10% (medians: the
//! ratios to ||g|| are heavy-tailed where the exact gradient is nearly 0);
//! a cell is the median over seeds of those run medians. The returns are
//! final-10% means, mean over seeds, as Table 4's.

use std::collections::BTreeMap;

use polars::prelude::*;
use serde::Serialize;

use crate::error::{Result, Tabled as _};
use crate::recording::tables::{floats, strings};

/// The gradient diagnostics of one phase of training. Equality is bit for
/// bit (NaN, not measured, equals NaN), as tables are compared across reruns.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GradientPhase {
    /// Cosine similarity of the mean estimate with the exact gradient.
    pub cosine: f64,
    /// Relative bias of the estimate.
    pub bias: f64,
    /// Relative variance of one estimate.
    pub variance: f64,
}

impl Default for GradientPhase {
    fn default() -> Self {
        Self {
            cosine: f64::NAN,
            bias: f64::NAN,
            variance: f64::NAN,
        }
    }
}

/// One Table 4 cell's mechanism columns (equal bit for bit, as [`GradientPhase`]).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Mechanism {
    /// Final-10% greedy return with the units in training mode, mean over seeds.
    pub train_mode_return: f64,
    /// The gradient diagnostics over the first 10% of training.
    pub early: GradientPhase,
    /// The same over the final 10%.
    pub late: GradientPhase,
}

impl Default for Mechanism {
    fn default() -> Self {
        Self {
            train_mode_return: f64::NAN,
            early: GradientPhase::default(),
            late: GradientPhase::default(),
        }
    }
}

impl PartialEq for GradientPhase {
    fn eq(&self, other: &Self) -> bool {
        [self.cosine, self.bias, self.variance]
            .iter()
            .zip([other.cosine, other.bias, other.variance])
            .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl PartialEq for Mechanism {
    fn eq(&self, other: &Self) -> bool {
        self.train_mode_return.to_bits() == other.train_mode_return.to_bits()
            && self.early == other.early
            && self.late == other.late
    }
}

const GRADIENT_COLUMNS: [&str; 3] = ["grad_cosine", "grad_bias", "grad_variance"];

/// Per run, the medians of the gradient columns (NaN points left out) and the
/// mean train-mode return over the points `phase` keeps (a frame of
/// [`crate::reports::stats::run_phase`]).
fn run_medians(phase: LazyFrame) -> Result<DataFrame> {
    let mut aggs = vec![col("eval_train_mode_return").mean()];
    aggs.extend(
        GRADIENT_COLUMNS
            .iter()
            .map(|&c| col(c).filter(col(c).is_not_nan()).median().alias(c)),
    );
    phase
        .group_by([col("experiment"), col("unit"), col("seed")])
        .agg(aggs)
        .sort(["experiment", "unit", "seed"], SortMultipleOptions::default())
        .collect()
        .tabled()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| !x.is_nan());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

type Cells = BTreeMap<(String, String), (Vec<f64>, [Vec<f64>; 3])>;

/// Groups a [`run_medians`] frame's runs by (experiment, unit).
fn cells(t: &DataFrame) -> Result<Cells> {
    let (e, u) = (strings(t, "experiment")?, strings(t, "unit")?);
    let ret = floats(t, "eval_train_mode_return")?;
    let g: Vec<Vec<f64>> = GRADIENT_COLUMNS.iter().map(|c| floats(t, c)).collect::<Result<_>>()?;
    let mut out = Cells::new();
    for i in 0..t.height() {
        let cell = out.entry((e[i].clone(), u[i].clone())).or_default();
        cell.0.push(ret[i]);
        for (k, col) in g.iter().enumerate() {
            cell.1[k].push(col[i]);
        }
    }
    Ok(out)
}

fn phase_of(grads: &[Vec<f64>; 3]) -> GradientPhase {
    GradientPhase {
        cosine: median(grads[0].clone()),
        bias: median(grads[1].clone()),
        variance: median(grads[2].clone()),
    }
}

/// The mechanism columns of every (experiment, unit) of a frame of runs.
pub fn mechanisms(all: &DataFrame) -> Result<BTreeMap<(String, String), Mechanism>> {
    let early = cells(&run_medians(crate::reports::stats::run_phase(
        all.clone(),
        crate::reports::stats::Tenth::First,
    )?)?)?;
    let late = cells(&run_medians(crate::reports::stats::run_phase(
        all.clone(),
        crate::reports::stats::Tenth::Final,
    )?)?)?;
    Ok(late
        .into_iter()
        .map(|(key, (ret, grads))| {
            let first = early.get(&key).map_or_else(GradientPhase::default, |c| phase_of(&c.1));
            let finite: Vec<f64> = ret.iter().copied().filter(|v| !v.is_nan()).collect();
            let m = Mechanism {
                train_mode_return: if finite.is_empty() {
                    f64::NAN
                } else {
                    finite.iter().sum::<f64>() / finite.len() as f64
                },
                early: first,
                late: phase_of(&grads),
            };
            (key, m)
        })
        .collect())
}

/// A value for the table: `–` for NaN, about 3 significant digits
/// otherwise, powers of ten from 10^4 on (the ratios to a vanishing ||g||).
pub fn short(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else if v.abs() >= 1e4 {
        format!("{v:.1e}")
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_leave_nan_out_and_values_print_short() {
        assert_eq!(median(vec![3.0, f64::NAN, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(vec![f64::NAN]).is_nan());
        assert_eq!(short(f64::NAN), "–");
        assert_eq!(short(0.123_456), "0.12");
        assert_eq!(short(12.34), "12.3");
        assert_eq!(short(1234.5), "1234");
        assert_eq!(short(240_362_616.0), "2.4e8");
    }
}
