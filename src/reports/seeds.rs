//! Per-seed outcomes and comparisons beside Table 4: which seeds formed a
//! working protocol (with a Wilson interval for the share), the probability
//! that one unit's run beats another's (rliable's probability of
//! improvement, with a bootstrap interval), and every run's scores in the
//! JSON layout that InstaDeep's marl-eval toolkit reads.
//!
//! - **Working protocol**: a seed whose final-10% score is within 10% of the
//!   gap between the no-communication floor (the no-comm baseline's mean on
//!   that experiment) and the experiment's best return
//!   ([`crate::experiments::registry::best_return`]): score >= best - 0.1 (best - floor).
//! - **Probability of improvement** P(A > B): over every pair of a seed of A
//!   and a seed of B, 1 when A's score is higher, 1/2 on a tie (the
//!   Mann-Whitney statistic over n m, as rliable computes it per task); its 95%
//!   interval resamples each unit's seeds with replacement.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use polars::prelude::DataFrame;
use rand::Rng as _;

use crate::communication::units::UnitKind;
use crate::error::Result;
use crate::reports::analysis::Table4Row;
use crate::reports::stats::BOOTSTRAP_RESAMPLES;

/// The Wilson score interval of `successes` out of `n` at normal quantile `z`
/// (1.96 for 95%); (0, 1) for n = 0.
pub fn wilson(successes: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The normal quantile of a two-sided 95% interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// P(A > B) over every pair of seeds, ties counting one half.
pub fn probability_of_improvement(a: &[f64], b: &[f64]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::NAN;
    }
    let wins: f64 = a
        .iter()
        .flat_map(|x| b.iter().map(move |y| (x, y)))
        .map(|(x, y)| match x.partial_cmp(y) {
            Some(std::cmp::Ordering::Greater) => 1.0,
            Some(std::cmp::Ordering::Equal) => 0.5,
            _ => 0.0,
        })
        .sum();
    wins / (a.len() * b.len()) as f64
}

/// A 95% percentile interval of [`probability_of_improvement`]: each resample
/// draws each unit's seeds with replacement. Deterministic given `rng`.
pub fn improvement_ci(a: &[f64], b: &[f64], resamples: usize, rng: &mut crate::rng::Rng) -> (f64, f64) {
    if a.is_empty() || b.is_empty() || resamples == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (mut ra, mut rb) = (vec![0.0; a.len()], vec![0.0; b.len()]);
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            ra.iter_mut().for_each(|v| *v = a[rng.random_range(0..a.len())]);
            rb.iter_mut().for_each(|v| *v = b[rng.random_range(0..b.len())]);
            probability_of_improvement(&ra, &rb)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| stats[((p * (resamples - 1) as f64).round() as usize).min(resamples - 1)];
    (q(0.025), q(0.975))
}

/// One Table 4 cell's seeds judged by the working-protocol rule.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedOutcome {
    /// Experiment.
    pub experiment: String,
    /// Unit.
    pub unit: String,
    /// Seeds whose score reached the threshold.
    pub working: usize,
    /// Seeds.
    pub seeds: usize,
    /// The threshold: best - 0.1 (best - floor).
    pub threshold: f64,
    /// 95% Wilson interval of working / seeds.
    pub interval: (f64, f64),
}

/// The no-comm floor and the best return of an experiment, if it has both and best > floor.
fn floor_and_best(rows: &[Table4Row], experiment: &str) -> Option<(f64, f64)> {
    let floor = rows
        .iter()
        .find(|r| r.experiment == experiment && r.unit == UnitKind::NoComm.name())?
        .mean;
    let best = crate::experiments::registry::best_return(experiment)?;
    (best > floor).then_some((floor, best))
}

/// Every cell's seeds by the working-protocol rule (experiments without a
/// no-comm floor or a best return are left out).
pub fn seed_outcomes(rows: &[Table4Row]) -> Vec<SeedOutcome> {
    rows.iter()
        .filter_map(|r| {
            let (floor, best) = floor_and_best(rows, &r.experiment)?;
            let threshold = best - 0.1 * (best - floor);
            let working = r.scores.iter().filter(|&&s| s >= threshold).count();
            Some(SeedOutcome {
                experiment: r.experiment.clone(),
                unit: r.unit.clone(),
                working,
                seeds: r.scores.len(),
                threshold,
                interval: wilson(working, r.scores.len(), Z95),
            })
        })
        .collect()
}

/// The Markdown sections: per-seed outcomes, then the probability of
/// improvement for every pair of units of each experiment.
pub fn seeds_markdown(rows: &[Table4Row]) -> String {
    let mut s = String::new();
    let outcomes = seed_outcomes(rows);
    if !outcomes.is_empty() {
        s.push_str(
            "\n## Per-seed outcomes\n\nA seed formed a **working protocol** when its final-10% score is within 10% \
             of the gap between the no-comm floor (that baseline's mean on the experiment) and the best return: \
             score >= best - 0.1 (best - floor). The share of seeds that did, with a 95% Wilson interval.\n\n\
             | experiment | unit | threshold | working seeds | share | 95% Wilson interval |\n|---|---|---|---|---|---|\n",
        );
        for o in &outcomes {
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} | {} / {} | {:.2} | [{:.2}, {:.2}] |",
                o.experiment,
                o.unit,
                o.threshold,
                o.working,
                o.seeds,
                o.working as f64 / o.seeds.max(1) as f64,
                o.interval.0,
                o.interval.1
            );
        }
    }
    s.push_str(&improvement_markdown(rows));
    s
}

/// Per experiment, P(row unit's run > column unit's run) with its 95% bootstrap interval.
fn improvement_markdown(rows: &[Table4Row]) -> String {
    let mut s = String::from(
        "\n## Probability of improvement\n\nP(A > B): the chance that a run of the row's unit A scores higher than a \
         run of the column's unit B (every pair of their seeds; a tie counts 1/2; rliable's probability of \
         improvement), with a 95% percentile bootstrap interval (each unit's seeds resampled).\n",
    );
    for e in crate::reports::analysis::first_seen(rows, |r| &r.experiment) {
        let cells: Vec<&Table4Row> = rows.iter().filter(|r| r.experiment == e).collect();
        let _ = write!(s, "\n### {e}\n\n| A \\ B |");
        for b in &cells {
            let _ = write!(s, " {} |", b.unit);
        }
        s.push_str(&format!("\n|---|{}\n", "---|".repeat(cells.len())));
        for a in &cells {
            let _ = write!(s, "| {} |", a.unit);
            for b in &cells {
                if a.unit == b.unit {
                    s.push_str(" – |");
                    continue;
                }
                let seed = crate::rng::derive_seed(0, &["improvement", e, &a.unit, &b.unit]);
                let mut rng = crate::rng::rng_from_seed(seed);
                let p = probability_of_improvement(&a.scores, &b.scores);
                if a.scores.len() < 2 && b.scores.len() < 2 {
                    // One seed against one: a single comparison, no interval.
                    let _ = write!(s, " {p:.2} (1 seed each) |");
                    continue;
                }
                let (lo, hi) = improvement_ci(&a.scores, &b.scores, BOOTSTRAP_RESAMPLES, &mut rng);
                let _ = write!(s, " {p:.2} [{lo:.2}, {hi:.2}] |");
            }
            s.push('\n');
        }
    }
    s
}

/// Most evaluation steps per run in the marl-eval export (and always the last).
pub const MARL_EVAL_STEPS: usize = 100;

/// The metric's name in the marl-eval export.
pub const MARL_EVAL_METRIC: &str = "episode_return";

/// Every run in marl-eval's raw-data layout: `{"disco": {experiment: {unit:
/// {"run_<seed>": {"step_<k>": {"step_count": iteration, "episode_return":
/// [mean evaluation return]}, ..., "absolute_metrics": {"episode_return":
/// [final-10% score]}}}}}}` (keys in byte order, as a JSON map sorts them).
/// Our tables keep each evaluation's mean return, not its episodes, so each
/// list holds that one value; at most [`MARL_EVAL_STEPS`] evaluations per
/// run are kept (evenly, and the last).
///
/// Typed rather than a `serde_json::Value` tree: a step is 16 bytes here
/// and about 600 as a tree (two maps and their keys), which at 20 seeds of
/// the paper was half the sweep's heap; [`crate::recording::tables::write_json`]
/// streams it to its file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarlEvalExport {
    /// experiment -> unit -> `run_<seed>` -> the run.
    experiments: BTreeMap<String, BTreeMap<String, BTreeMap<String, MarlEvalRun>>>,
}

/// One run of the marl-eval export: its kept evaluations (iteration, mean
/// return) in order, and its final-10% score where Table 4 has it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarlEvalRun {
    steps: Vec<(i64, f64)>,
    score: Option<f64>,
}

impl MarlEvalExport {
    /// The export of the runs in `all` (every row of a run table), with
    /// their scores from `rows`.
    pub fn of_runs(all: &DataFrame, rows: &[Table4Row]) -> Result<Self> {
        use crate::recording::tables::{floats, run_spans};
        let (it, ret) = (floats(all, "iteration")?, floats(all, "eval_return")?);
        type Runs = BTreeMap<(String, String, i64), Vec<(i64, f64)>>;
        let mut runs: Runs = BTreeMap::new();
        for (key, rows) in run_spans(all)? {
            runs.entry(key)
                .or_default()
                .extend(rows.map(|i| (it[i] as i64, ret[i])));
        }
        let mut export = Self::default();
        for ((exp, unit, k), mut points) in runs {
            points.sort_by_key(|p| p.0);
            let stride = points.len().div_ceil(MARL_EVAL_STEPS).max(1);
            let last = points.len().saturating_sub(1);
            let steps = points
                .iter()
                .enumerate()
                .filter(|(j, _)| j % stride == 0 || *j == last)
                .map(|(_, p)| *p)
                .collect();
            let score = rows
                .iter()
                .find(|r| r.experiment == exp && r.unit == unit)
                .and_then(|r| r.scores.get(k as usize).copied());
            export
                .experiments
                .entry(exp)
                .or_default()
                .entry(unit)
                .or_default()
                .insert(format!("run_{k}"), MarlEvalRun { steps, score });
        }
        Ok(export)
    }

    /// Adds another part's runs (one cell's, or one figure's): a unit's runs
    /// are in one part, so a unit already here is replaced.
    pub fn merge(&mut self, part: MarlEvalExport) {
        for (experiment, units) in part.experiments {
            self.experiments.entry(experiment).or_default().extend(units);
        }
    }

    /// Each experiment the export holds, with how many units it has runs of.
    pub fn units_per_experiment(&self) -> Vec<(&str, usize)> {
        self.experiments.iter().map(|(e, u)| (e.as_str(), u.len())).collect()
    }
}

impl serde::Serialize for MarlEvalExport {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap as _;
        let mut map = serializer.serialize_map(None)?;
        if !self.experiments.is_empty() {
            map.serialize_entry("disco", &self.experiments)?;
        }
        map.end()
    }
}

impl serde::Serialize for MarlEvalRun {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap as _;
        /// One `{"episode_return": [value], "step_count": iteration}` (its keys in order).
        struct Step(Option<i64>, f64);
        impl serde::Serialize for Step {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
                let mut map = serializer.serialize_map(None)?;
                map.serialize_entry(MARL_EVAL_METRIC, &[self.1])?;
                if let Some(iteration) = self.0 {
                    map.serialize_entry("step_count", &iteration)?;
                }
                map.end()
            }
        }
        let mut entries: Vec<(String, Step)> = self
            .steps
            .iter()
            .enumerate()
            .map(|(k, &(iteration, value))| (format!("step_{k}"), Step(Some(iteration), value)))
            .collect();
        if let Some(score) = self.score {
            entries.push(("absolute_metrics".into(), Step(None, score)));
        }
        // A JSON map's keys in byte order: "absolute_metrics", "step_0", "step_1", "step_10", ...
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        let mut map = serializer.serialize_map(Some(entries.len()))?;
        for (key, step) in &entries {
            map.serialize_entry(key, step)?;
        }
        map.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The typed export writes marl-eval's layout with a JSON map's key order
    /// (the bytes of the same export as a `serde_json::Value`), a non-finite
    /// return as null, and no "disco" key when empty.
    #[test]
    fn the_marl_eval_export_writes_its_layout_in_key_order() {
        let steps: Vec<(i64, f64)> = (0..12)
            .map(|k| (100 * (k + 1), if k == 3 { f64::NAN } else { k as f64 / 4.0 }))
            .collect();
        let run = |score| MarlEvalRun {
            steps: steps.clone(),
            score,
        };
        let mut export = MarlEvalExport::default();
        let units = BTreeMap::from([(
            "ste".to_string(),
            BTreeMap::from([
                ("run_0".to_string(), run(Some(2.5))),
                ("run_10".to_string(), run(None)),
                ("run_2".to_string(), run(Some(1.0))),
            ]),
        )]);
        export.merge(MarlEvalExport {
            experiments: BTreeMap::from([("complex_matrix".to_string(), units)]),
        });
        let text = serde_json::to_string_pretty(&export).unwrap();
        let tree: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(
            text,
            serde_json::to_string_pretty(&tree).unwrap(),
            "keys in a JSON map's order"
        );
        let r0 = &tree["disco"]["complex_matrix"]["ste"]["run_0"];
        assert_eq!(r0["absolute_metrics"], serde_json::json!({ "episode_return": [2.5] }));
        assert_eq!(
            r0["step_11"],
            serde_json::json!({ "episode_return": [2.75], "step_count": 1200 })
        );
        assert!(r0["step_3"]["episode_return"][0].is_null(), "NaN is written as null");
        assert!(tree["disco"]["complex_matrix"]["ste"]["run_10"]
            .get("absolute_metrics")
            .is_none());
        assert!(text.find("\"absolute_metrics\"").unwrap() < text.find("\"step_0\"").unwrap());
        assert!(text.find("\"step_10\"").unwrap() < text.find("\"step_2\"").unwrap());
        assert_eq!(export.units_per_experiment(), [("complex_matrix", 1)]);
        assert_eq!(serde_json::to_string(&MarlEvalExport::default()).unwrap(), "{}");
    }

    fn row(experiment: &str, unit: &str, scores: &[f64]) -> Table4Row {
        Table4Row {
            experiment: experiment.into(),
            unit: unit.into(),
            mean: scores.iter().sum::<f64>() / scores.len() as f64,
            std: 0.0,
            iqm: 0.0,
            ci: (0.0, 0.0),
            seeds: scores.len(),
            scores: scores.to_vec(),
            iterations: 100,
            points: 10,
            message_entropy: 0.0,
            speaker_consistency: 0.0,
            causal_influence: 0.0,
            mechanism: Default::default(),
        }
    }

    #[test]
    fn wilson_intervals_match_the_formula_s_known_values() {
        // Values from the closed form (e.g. Newcombe 1998's table): 0/5, 5/5, 3/10, 15/20.
        let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 5e-4 && (a.1 - b.1).abs() < 5e-4;
        assert!(close(wilson(0, 5, Z95), (0.0, 0.4345)), "{:?}", wilson(0, 5, Z95));
        assert!(close(wilson(5, 5, Z95), (0.5655, 1.0)), "{:?}", wilson(5, 5, Z95));
        assert!(close(wilson(3, 10, Z95), (0.1078, 0.6032)), "{:?}", wilson(3, 10, Z95));
        assert!(
            close(wilson(15, 20, Z95), (0.5313, 0.8881)),
            "{:?}",
            wilson(15, 20, Z95)
        );
        // More seeds, narrower.
        let (a, b) = (wilson(3, 5, Z95), wilson(30, 50, Z95));
        assert!(b.1 - b.0 < a.1 - a.0);
    }

    #[test]
    fn probability_of_improvement_counts_pairs_and_ties() {
        assert_eq!(probability_of_improvement(&[2.0, 3.0], &[0.0, 1.0]), 1.0);
        assert_eq!(probability_of_improvement(&[0.0, 1.0], &[2.0, 3.0]), 0.0);
        assert_eq!(probability_of_improvement(&[1.0, 1.0], &[1.0]), 0.5);
        // 1 > 0 (win), 1 vs 1 (tie), 1 < 2, 3 > 0, 3 > 1, 3 > 2: (1 + 0.5 + 0 + 3) / 6.
        assert!((probability_of_improvement(&[1.0, 3.0], &[0.0, 1.0, 2.0]) - 4.5 / 6.0).abs() < 1e-12);
        // P(A > B) + P(B > A) = 1 (ties split).
        let (a, b) = ([0.3, 0.9, 0.5, 0.5], [0.5, 0.1, 0.7]);
        let sum = probability_of_improvement(&a, &b) + probability_of_improvement(&b, &a);
        assert!((sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn improvement_intervals_contain_the_estimate_and_separate_clear_winners() {
        let mut rng = crate::rng::rng_from_seed(7);
        let (a, b) = ([0.9, 0.8, 0.95, 0.7, 0.85], [0.6, 0.75, 0.5, 0.65, 0.9]);
        let p = probability_of_improvement(&a, &b);
        let (lo, hi) = improvement_ci(&a, &b, 2000, &mut rng);
        assert!(lo <= p && p <= hi, "{lo} {p} {hi}");
        assert!(lo < hi);
        // Every seed of A above every seed of B: every resample says 1.
        assert_eq!(improvement_ci(&[5.0, 6.0], &[1.0, 2.0], 500, &mut rng), (1.0, 1.0));
    }

    #[test]
    fn the_working_protocol_rule_uses_the_floor_and_the_best_return() {
        // Simple Matrix: best 3; floor = no-comm's mean 1.5; threshold 3 - 0.15 = 2.85.
        let rows = vec![
            row("simple_matrix", "ste", &[3.0, 2.9, 2.84, 2.0]),
            row("simple_matrix", "no-comm", &[1.5, 1.5]),
        ];
        let o = seed_outcomes(&rows);
        let ste = o.iter().find(|o| o.unit == "ste").unwrap();
        assert!((ste.threshold - 2.85).abs() < 1e-12);
        assert_eq!((ste.working, ste.seeds), (2, 4));
        assert_eq!(ste.interval, wilson(2, 4, Z95));
        // No floor, no verdict.
        assert!(seed_outcomes(&[row("simple_matrix", "ste", &[3.0])]).is_empty());
        let md = seeds_markdown(&rows);
        assert!(md.contains("| simple_matrix | ste | 2.850 | 2 / 4 | 0.50 |"), "{md}");
        assert!(md.contains("### simple_matrix"), "{md}");
    }
}
