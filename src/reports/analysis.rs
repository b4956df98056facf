//! The statistics of result tables: Table 4 (the paper's pooled final-10%
//! mean and std, per-seed scores, IQM, bootstrap CIs, the aggregate across
//! experiments), curves over seeds, and protocol shares; all summaries of
//! tables are computed here, with polars, so a figure's outcome and Table 4
//! cannot disagree. Reading and writing the tables is [`crate::recording::tables`].
//!
//! [`table4`] reads every run table in a folder and computes, per experiment
//! and unit, the mean and standard deviation of the evaluation return over the
//! final 10% of training iterations, pooled over seeds (paper Table 4).

use std::path::PathBuf;

use polars::prelude::*;
use serde::Serialize;

use crate::communication::units::UnitKind;
use crate::error::{Result, Tabled as _};
use crate::recording::tables::{floats, read_runs, strings};
use crate::reports::stats::{final_tenth, iqm, mean_of, stratified_bootstrap_ci, BOOTSTRAP_RESAMPLES};
use crate::schema::{ITERATION, METRICS};

/// One row of our Table 4.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table4Row {
    /// Experiment name.
    pub experiment: String,
    /// Unit name.
    pub unit: String,
    /// Mean evaluation return over the final 10% of iterations, pooled over
    /// seeds ([`denoised`](crate::reports::stats::denoised), as the claims' means are).
    pub mean: f64,
    /// Its standard deviation (ddof 1).
    pub std: f64,
    /// Interquartile mean of the per-seed scores (a seed's score: the mean of its final 10%).
    pub iqm: f64,
    /// 95% bootstrap confidence interval of the mean of the per-seed scores.
    pub ci: (f64, f64),
    /// Number of seeds.
    pub seeds: usize,
    /// The per-seed scores, in seed order.
    pub scores: Vec<f64>,
    /// Training iterations of the runs (their largest evaluated iteration).
    pub iterations: u64,
    /// Evaluation points pooled.
    pub points: usize,
    /// Final-10% message entropy H(m), mean over seeds (bits).
    pub message_entropy: f64,
    /// Final-10% speaker consistency I(observation; m), mean over seeds (bits).
    pub speaker_consistency: f64,
    /// Final-10% causal influence, mean over seeds (bits).
    pub causal_influence: f64,
    /// The train/eval gap and the gradient diagnostics ([`crate::reports::mechanism`]).
    pub mechanism: crate::reports::mechanism::Mechanism,
}

/// Table 4 from result frames (concatenated): the final 10% of each run,
/// pooled over seeds, per experiment and unit.
pub fn table4_frame(df: DataFrame) -> Result<DataFrame> {
    let out = final_tenth(df)?
        .group_by([col("experiment"), col("unit")])
        .agg([
            col("eval_return").mean().alias("mean"),
            col("eval_return").std(1).alias("std"),
            col("seed").n_unique().alias("seeds"),
            col("last_iteration").max().alias("iterations"),
            col("eval_return").count().alias("points"),
        ])
        .sort(["experiment", "unit"], SortMultipleOptions::default())
        .collect()
        .tabled()?;
    Ok(out)
}

/// Per-seed scores: each run's final-10% mean of the return and of the
/// communication metrics.
pub fn seed_scores_frame(df: DataFrame) -> Result<DataFrame> {
    let out = final_tenth(df)?
        .group_by([col("experiment"), col("unit"), col("seed")])
        .agg([
            col("eval_return").mean().alias("score"),
            col("message_entropy").mean(),
            col("speaker_consistency").mean(),
            col("causal_influence").mean(),
        ])
        .sort(["experiment", "unit", "seed"], SortMultipleOptions::default())
        .collect()
        .tabled()?;
    Ok(out)
}

/// Reads every run table under the given folders (`<dir>/runs/<binary>/*.csv`,
/// as sweeps and their shards write them) and computes Table 4. The same run
/// (experiment, unit, seed) in two files is an error naming both.
pub fn table4(dirs: &[PathBuf]) -> Result<Vec<Table4Row>> {
    table4_rows(read_all(dirs)?)
}

/// Every run table under the given folders as one frame ([`read_runs`]).
pub fn read_all(dirs: &[PathBuf]) -> Result<DataFrame> {
    read_runs(&crate::recording::tables::run_tables(dirs)?)
}

/// Table 4's rows of a frame of runs ([`read_runs`]): per experiment and unit,
/// the pooled final-10% statistics, the per-seed scores with their IQM and
/// bootstrap CI, and the final communication metrics; in the paper's order.
pub fn table4_rows(all: DataFrame) -> Result<Vec<Table4Row>> {
    let t = table4_frame(all.clone())?;
    let mechanisms = crate::reports::mechanism::mechanisms(&all)?;
    let scores = seed_scores_frame(all)?;
    let (se, su) = (strings(&scores, "experiment")?, strings(&scores, "unit")?);
    let sc = floats(&scores, "score")?;
    let (sh, ss, si) = (
        floats(&scores, "message_entropy")?,
        floats(&scores, "speaker_consistency")?,
        floats(&scores, "causal_influence")?,
    );
    let (e, u, m, sd, n, it, pts) = (
        strings(&t, "experiment")?,
        strings(&t, "unit")?,
        floats(&t, "mean")?,
        floats(&t, "std")?,
        floats(&t, "seeds")?,
        floats(&t, "iterations")?,
        floats(&t, "points")?,
    );
    let mut rows: Vec<Table4Row> = (0..t.height())
        .map(|i| {
            let idx: Vec<usize> = (0..scores.height())
                .filter(|&j| se[j] == e[i] && su[j] == u[i])
                .collect();
            let pick = |v: &[f64]| idx.iter().map(|&j| v[j]).collect::<Vec<f64>>();
            let seed_scores = pick(&sc);
            let mut rng = crate::rng::rng_from_seed(crate::rng::derive_seed(0, &["bootstrap", &e[i], &u[i]]));
            Table4Row {
                experiment: e[i].clone(),
                unit: u[i].clone(),
                mean: crate::reports::stats::denoised(m[i]),
                std: if sd[i].is_nan() { 0.0 } else { sd[i] },
                iqm: iqm(&seed_scores),
                ci: stratified_bootstrap_ci(&[&seed_scores], mean_of, BOOTSTRAP_RESAMPLES, 0.95, &mut rng),
                seeds: n[i] as usize,
                scores: seed_scores.clone(),
                iterations: it[i] as u64,
                points: pts[i] as usize,
                message_entropy: mean_of(&pick(&sh)),
                speaker_consistency: mean_of(&pick(&ss)),
                causal_influence: mean_of(&pick(&si)),
                mechanism: mechanisms
                    .get(&(e[i].clone(), u[i].clone()))
                    .copied()
                    .unwrap_or_default(),
            }
        })
        .collect();
    sort_paper_order(&mut rows);
    Ok(rows)
}

/// Table 4 from every run table under the folders, one cell's runs read at
/// a time ([`crate::recording::tables::run_tables_by_cell`]; a row depends
/// on its cell's runs only, so the rows are those of one frame of every
/// run), `each` given each cell's frame and rows (the marl-eval export
/// reads them there).
pub fn table4_by_cell(
    dirs: &[PathBuf],
    each: impl FnMut(&DataFrame, &[Table4Row]) -> Result<()>,
) -> Result<Vec<Table4Row>> {
    table4_of_cells(crate::recording::tables::run_tables_by_cell(dirs)?, each)
}

/// Table 4 of run tables grouped by cell, one group read at a time ([`table4_by_cell`]).
pub fn table4_of_cells(
    cells: Vec<Vec<PathBuf>>,
    mut each: impl FnMut(&DataFrame, &[Table4Row]) -> Result<()>,
) -> Result<Vec<Table4Row>> {
    let mut rows = Vec::new();
    for paths in cells {
        let df = read_runs(&paths)?;
        let part = table4_rows(df.clone())?;
        each(&df, &part)?;
        rows.extend(part);
    }
    sort_paper_order(&mut rows);
    Ok(rows)
}

/// Paper order: experiments as in Table 4, units as in its columns, baselines after.
fn sort_paper_order(rows: &mut [Table4Row]) {
    rows.sort_by_key(|r| {
        let u = UnitKind::ALL
            .iter()
            .position(|x| x.name() == r.unit)
            .unwrap_or(UnitKind::ALL.len());
        (
            crate::experiments::registry::table_rank(&r.experiment),
            r.experiment.clone(),
            u,
            r.unit.clone(),
        )
    });
}

/// Per-unit curves over seeds of every metric: at each iteration, the mean and
/// the standard deviation (ddof 1; 0 for one seed) over the seeds of a unit.
#[derive(Debug, Clone, Default)]
pub struct Curves {
    /// (unit, column) -> the curve.
    curves: std::collections::BTreeMap<(String, &'static str), Curve>,
}

/// (iteration, mean, std) points of one curve, by iteration.
pub type Curve = Vec<(usize, f64, f64)>;

impl Curves {
    /// The curves of run tables grouped by cell (one unit's each), one group
    /// read at a time, `prepare` applied to each group's frame first (a
    /// unit's curves depend on its runs only).
    pub fn of_cells(cells: &[Vec<PathBuf>], prepare: impl Fn(DataFrame) -> Result<DataFrame>) -> Result<Self> {
        let mut curves = std::collections::BTreeMap::new();
        for paths in cells {
            curves.extend(Self::of(&prepare(read_runs(paths)?)?)?.curves);
        }
        Ok(Self { curves })
    }

    /// Adds the curves of other units (those of a unit already here are replaced).
    pub fn extend(&mut self, other: Curves) {
        self.curves.extend(other.curves);
    }

    /// The curves of a frame of runs ([`read_runs`]): one polars group_by,
    /// read out once.
    pub fn of(df: &DataFrame) -> Result<Self> {
        let mut aggs = Vec::new();
        for m in METRICS {
            aggs.push(col(m.column).mean().alias(format!("{}_mean", m.column)));
            aggs.push(
                col(m.column)
                    .std(1)
                    .fill_null(lit(0.0))
                    .alias(format!("{}_std", m.column)),
            );
        }
        let frame = df
            .clone()
            .lazy()
            .group_by([col("unit"), col(ITERATION)])
            .agg(aggs)
            .sort(["unit", ITERATION], SortMultipleOptions::default())
            .collect()
            .tabled()?;
        let units = strings(&frame, "unit")?;
        let its = floats(&frame, ITERATION)?;
        let mut curves = std::collections::BTreeMap::new();
        for m in METRICS {
            let means = floats(&frame, &format!("{}_mean", m.column))?;
            let sds = floats(&frame, &format!("{}_std", m.column))?;
            for i in 0..units.len() {
                curves
                    .entry((units[i].clone(), m.column))
                    .or_insert_with(Vec::new)
                    .push((its[i] as usize, means[i], sds[i]));
            }
        }
        Ok(Self { curves })
    }

    /// (iteration, mean, std) of `column` for `unit`, by iteration; empty for a
    /// unit without runs (or a column that is not a metric of the schema).
    pub fn get(&self, unit: &str, column: &str) -> Curve {
        self.curves
            .iter()
            .find(|((u, c), _)| u == unit && *c == column)
            .map(|(_, v)| v.clone())
            .unwrap_or_default()
    }
}

/// One unit across experiments.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregateRow {
    /// Unit name.
    pub unit: String,
    /// IQM of the normalised per-seed scores of every experiment.
    pub iqm: f64,
    /// 95% stratified-bootstrap CI of that IQM (experiments are the strata).
    pub ci: (f64, f64),
    /// Mean of the normalised per-seed scores (the IQM trims a quarter of the
    /// runs at each end, so a failure on one experiment in four can vanish
    /// from it; the mean and the worst experiment keep it in view).
    pub mean: f64,
    /// The experiment with the lowest normalised mean, and that mean.
    pub worst: (String, f64),
    /// Experiments pooled.
    pub experiments: usize,
    /// Runs pooled.
    pub runs: usize,
}

/// Every unit across experiments, as rliable aggregates tasks: each seed's score
/// is normalised to (score - floor) / (best - floor), with floor the
/// no-communication baseline's mean on that experiment and best
/// [`crate::experiments::registry::best_return`] (0: no better than not talking; 1: the best return); the
/// IQM of all normalised runs, with a 95% stratified-bootstrap CI (resampling
/// seeds within each experiment). Uses the paper's experiments
/// ([`crate::experiments::registry::Experiment::PAPER`]: the Switch Riddle has its own
/// rows) that have a floor and a best, and the units present on all of them.
pub fn aggregate(rows: &[Table4Row]) -> Vec<AggregateRow> {
    let paper = |name: &str| {
        crate::experiments::registry::Experiment::from_name(name)
            .is_some_and(|e| crate::experiments::registry::Experiment::PAPER.contains(&e))
    };
    let floors: Vec<(&str, f64, f64)> = rows
        .iter()
        .filter(|r| r.unit == UnitKind::NoComm.name() && paper(&r.experiment))
        .filter_map(|r| {
            crate::experiments::registry::best_return(&r.experiment).map(|best| (r.experiment.as_str(), r.mean, best))
        })
        .filter(|(_, floor, best)| best > floor)
        .collect();
    if floors.is_empty() {
        return Vec::new();
    }
    first_seen(rows, |r| &r.unit)
        .into_iter()
        .filter_map(|u| {
            let strata: Vec<Vec<f64>> = floors
                .iter()
                .map(|&(e, floor, best)| {
                    rows.iter()
                        .find(|r| r.experiment == e && r.unit == u)
                        .map(|r| r.scores.iter().map(|s| (s - floor) / (best - floor)).collect())
                })
                .collect::<Option<_>>()?;
            let pooled: Vec<f64> = strata.iter().flatten().copied().collect();
            let refs: Vec<&[f64]> = strata.iter().map(|v| v.as_slice()).collect();
            let mean_of = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let worst = floors
                .iter()
                .zip(&strata)
                .map(|(f, v)| (f.0.to_string(), mean_of(v)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or_default();
            let mut rng = crate::rng::rng_from_seed(crate::rng::derive_seed(0, &["aggregate", u]));
            Some(AggregateRow {
                unit: u.to_string(),
                iqm: iqm(&pooled),
                ci: stratified_bootstrap_ci(&refs, iqm, BOOTSTRAP_RESAMPLES, 0.95, &mut rng),
                mean: mean_of(&pooled),
                worst,
                experiments: strata.len(),
                runs: pooled.len(),
            })
        })
        .collect()
}

/// The aggregate table as Markdown (empty when no experiment has a no-comm floor).
pub fn aggregate_markdown(rows: &[AggregateRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\n## Across experiments\n\nEach seed's score normalised to (score - floor) / (best - floor): floor = the \
         no-comm baseline's mean on that experiment, best = the game's maximum (3, 5, 10) or, for the \
         speaker-listener, a scripted goal-seeking listener (-12.29). IQM over all runs, 95% stratified-bootstrap \
         CI (seeds resampled within each experiment); the mean, and the experiment with the lowest normalised \
         mean, because the IQM drops a quarter of the runs at each end and so can hide a failure on one \
         experiment of four.\n\n| unit | normalised IQM | 95% CI | normalised mean | worst experiment | experiments | runs |\n|---|---|---|---|---|---|---|\n",
    );
    // -0.000 reads as a sign where there is none.
    let f = |x: f64| format!("{:.3}", if x.abs() < 5e-4 { 0.0 } else { x });
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | [{}, {}] | {} | {} {} | {} | {} |\n",
            r.unit,
            f(r.iqm),
            f(r.ci.0),
            f(r.ci.1),
            f(r.mean),
            r.worst.0,
            f(r.worst.1),
            r.experiments,
            r.runs
        ));
    }
    s
}

/// What a table was computed from, the same whether the runs were read from
/// their tables or from the published sets: the number of runs.
pub fn sources_label(rows: &[Table4Row]) -> String {
    let runs: usize = rows.iter().map(|r| r.seeds).sum();
    format!(
        "{runs} runs (their tables under `analysis/data/runs/`, or the published sets `analysis/runs/*.csv.xz`, whose schema is in `analysis/README.md`)"
    )
}

/// The distinct values of `key` over the rows, in the order they first appear
/// (Table 4's rows are sorted, so: the experiments or units in table order).
pub fn first_seen<'a>(rows: &'a [Table4Row], key: impl Fn(&'a Table4Row) -> &'a str) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for r in rows {
        let k = key(r);
        if !out.contains(&k) {
            out.push(k);
        }
    }
    out
}

/// Our Table 4 beside the paper's, as Markdown, with the statistics beyond mean ± std
/// and the final communication metrics.
pub fn table4_markdown(rows: &[Table4Row]) -> String {
    let mut s = String::from(
        "| experiment | unit | ours: mean ± std | IQM | 95% CI of the mean | paper: mean ± std | seeds | iterations | H(m) | I(obs; m) | influence |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let paper = crate::experiments::registry::paper_cell(&r.experiment, &r.unit)
            .map(|(m, sd)| format!("{m:.3} ± {sd:.3}"))
            .unwrap_or_else(|| "–".into());
        // One seed has no interval of its mean (a resample is the seed itself).
        let ci = if r.seeds < 2 {
            "–".to_string()
        } else {
            format!("[{:.3}, {:.3}]", r.ci.0, r.ci.1)
        };
        s.push_str(&format!(
            "| {} | {} | {:.3} ± {:.3} | {:.3} | {ci} | {} | {} | {} | {:.2} | {:.2} | {:.2} |\n",
            r.experiment,
            r.unit,
            r.mean,
            r.std,
            r.iqm,
            paper,
            r.seeds,
            r.iterations,
            r.message_entropy,
            r.speaker_consistency,
            r.causal_influence
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::tables::{frame, write_atomic, write_csv, RunTable};
    use crate::schema::EvalPoint;

    fn pt(iteration: usize, eval_return: f64) -> EvalPoint {
        EvalPoint {
            eval_return,
            ..EvalPoint::zero(iteration)
        }
    }

    fn one_run(experiment: &'static str, unit: &'static str, seed: usize, points: &[EvalPoint]) -> DataFrame {
        frame(&[RunTable {
            experiment,
            unit,
            seed,
            points,
        }])
        .unwrap()
    }

    #[test]
    fn table4_pools_the_final_tenth_over_seeds() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        // 20 points per run; the final 10% are iterations 190 and 200.
        let a: Vec<EvalPoint> = (1..=20).map(|i| pt(i * 10, if i > 18 { 3.0 } else { 0.0 })).collect();
        let b: Vec<EvalPoint> = (1..=20).map(|i| pt(i * 10, if i > 18 { 1.0 } else { 9.0 })).collect();
        let runs = dir.join("runs").join("fig6_simple_matrix");
        write_csv(&runs.join("ste-seed0.csv"), &mut one_run("simple_matrix", "ste", 0, &a)).unwrap();
        write_csv(&runs.join("ste-seed1.csv"), &mut one_run("simple_matrix", "ste", 1, &b)).unwrap();
        // A figure's whole table beside the runs is not counted twice.
        write_csv(
            &dir.join("fig6_simple_matrix.csv"),
            &mut one_run("simple_matrix", "ste", 0, &a),
        )
        .unwrap();
        let rows = table4(std::slice::from_ref(&dir)).unwrap();
        assert_eq!(rows.len(), 1);
        let r = &rows[0];
        assert_eq!((r.seeds, r.iterations, r.points), (2, 200, 4));
        assert!((r.mean - 2.0).abs() < 1e-12);
        // Sample std of [3, 3, 1, 1] = sqrt(4/3).
        assert!((r.std - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // Seed scores 3 and 1: IQM of two values is their mean; the CI lies within them.
        assert!((r.iqm - 2.0).abs() < 1e-12);
        assert!(r.ci.0 >= 1.0 && r.ci.1 <= 3.0 && r.ci.0 < r.ci.1, "{:?}", r.ci);
        let md = table4_markdown(&rows);
        assert!(md.contains("2.999 ± 0.005"), "{md}");
        // The same run in a second folder (a shard's) is an error naming both files.
        let other = dir.join("other");
        write_csv(
            &other.join("runs").join("fig6_simple_matrix").join("ste-seed1.csv"),
            &mut one_run("simple_matrix", "ste", 1, &b),
        )
        .unwrap();
        let e = table4(&[dir.clone(), other.clone()]).unwrap_err().to_string();
        assert!(e.contains("seed 1") && e.contains("ste-seed1.csv"), "{e}");
        // A malformed table is a clear error naming the file.
        write_atomic(&runs.join("bad.csv"), b"experiment,unit\nx,y\n").unwrap();
        let e = table4(std::slice::from_ref(&dir)).unwrap_err().to_string();
        assert!(e.contains("bad.csv") && e.contains("seed"), "{e}");
    }

    #[test]
    fn empty_or_missing_folder_is_an_error() {
        let e = table4(&[PathBuf::from("/no/such/folder")]).unwrap_err().to_string();
        assert!(e.contains("/no/such/folder"));
    }

    #[test]
    fn the_aggregate_normalises_between_the_no_comm_floor_and_the_best_return() {
        let row = |experiment: &str, unit: &str, scores: Vec<f64>| Table4Row {
            experiment: experiment.into(),
            unit: unit.into(),
            mean: mean_of(&scores),
            std: 0.0,
            iqm: iqm(&scores),
            ci: (0.0, 0.0),
            seeds: scores.len(),
            scores,
            iterations: 100,
            points: 10,
            message_entropy: 0.0,
            speaker_consistency: 0.0,
            causal_influence: 0.0,
            mechanism: Default::default(),
        };
        let rows = vec![
            row("simple_matrix", "ste", vec![3.0, 3.0, 3.0]),
            row("simple_matrix", "dru", vec![2.25, 2.25, 2.25]),
            row("simple_matrix", "no-comm", vec![1.5, 1.5, 1.5]),
            row("error_correction", "ste", vec![10.0, 10.0, 10.0]),
            row("error_correction", "dru", vec![7.5, 7.5, 7.5]),
            row("error_correction", "no-comm", vec![5.0, 5.0, 5.0]),
            // A unit missing from one experiment is left out.
            row("error_correction", "gs", vec![9.0, 9.0, 9.0]),
            // Perfect on one experiment, at no-comm on the other.
            row("simple_matrix", "st-gs", vec![3.0, 3.0, 3.0]),
            row("error_correction", "st-gs", vec![5.0, 5.0, 5.0]),
        ];
        let agg = aggregate(&rows);
        // One row per unit, in first-seen order.
        let names: Vec<&str> = agg.iter().map(|r| r.unit.as_str()).collect();
        assert_eq!(names, ["ste", "dru", "no-comm", "st-gs"]);
        let get = |u: &str| agg.iter().find(|r| r.unit == u).cloned();
        let ste = get("ste").unwrap();
        assert_eq!((ste.iqm, ste.ci, ste.experiments, ste.runs), (1.0, (1.0, 1.0), 2, 6));
        assert_eq!(get("dru").unwrap().iqm, 0.5);
        assert_eq!(get("no-comm").unwrap().iqm, 0.0);
        assert!(get("gs").is_none());
        let st_gs = get("st-gs").unwrap();
        assert_eq!(
            (st_gs.mean, st_gs.worst.clone()),
            (0.5, ("error_correction".to_string(), 0.0))
        );
        let md = aggregate_markdown(&agg);
        assert!(
            md.contains("| ste | 1.000 | [1.000, 1.000] | 1.000 | simple_matrix 1.000 | 2 | 6 |"),
            "{md}"
        );
        assert!(md.contains("| 0.500 | error_correction 0.000 | 2 | 6 |"), "{md}");
        // Without a floor there is nothing to normalise by.
        assert!(aggregate(&rows[..2]).is_empty());
    }

    /// Curves over seeds and the final-10% statistic, both by polars from one frame.
    #[test]
    fn curves_and_final_means() {
        let a = [pt(10, 1.0), pt(20, 2.0)];
        let b = [pt(10, 3.0), pt(20, 4.0)];
        let df = frame(&[
            RunTable {
                experiment: "x",
                unit: "ste",
                seed: 0,
                points: &a,
            },
            RunTable {
                experiment: "x",
                unit: "ste",
                seed: 1,
                points: &b,
            },
            RunTable {
                experiment: "x",
                unit: "dru",
                seed: 0,
                points: &a,
            },
        ])
        .unwrap();
        let curves = Curves::of(&df).unwrap();
        let c = curves.get("ste", "eval_return");
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].0, 10);
        assert!((c[0].1 - 2.0).abs() < 1e-12 && (c[0].2 - 2f64.sqrt()).abs() < 1e-12);
        // One seed: no spread.
        assert_eq!(curves.get("dru", "eval_return"), vec![(10, 1.0, 0.0), (20, 2.0, 0.0)]);
        assert!(curves.get("gs", "eval_return").is_empty());
        let run: Vec<EvalPoint> = (1..=10).map(|i| pt(i * 100, i as f64)).collect();
        let rows = table4_rows(one_run("x", "ste", 0, &run)).unwrap();
        assert_eq!((rows[0].mean, rows[0].points), (10.0, 1));
    }
}

/// Message entropy and speaker consistency (bits) of final protocols
/// (observation x message counts as sent), mean over the protocols given (NaN for none).
pub fn protocol_metrics<'a>(protocols: impl Iterator<Item = &'a ndarray::Array2<u64>>) -> (f64, f64) {
    mean_pairs(protocols.map(protocol_metric_pair))
}

/// One final protocol's (message entropy, speaker consistency), bits.
pub fn protocol_metric_pair(protocol: &ndarray::Array2<u64>) -> (f64, f64) {
    (
        crate::communication::metrics::message_entropy(protocol),
        crate::communication::metrics::speaker_consistency(protocol),
    )
}

/// The means of pairs, each member over the pairs given, in their order (NaN for none).
pub fn mean_pairs(pairs: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (a, b): (Vec<f64>, Vec<f64>) = pairs.unzip();
    (mean_of(&a), mean_of(&b))
}

/// The share of received messages that could have come from more than one input
/// number (the paper's "overlap", claim 7): the total count of every message
/// (column) seen for at least two inputs (rows), over the total count.
pub fn overlap_share(counts: &ndarray::Array2<u64>) -> f64 {
    let total: u64 = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let ambiguous: u64 = counts
        .columns()
        .into_iter()
        .filter(|c| c.iter().filter(|&&v| v > 0).count() >= 2)
        .map(|c| c.sum())
        .sum();
    ambiguous as f64 / total as f64
}

/// The share of received messages that a majority decoder (each message read as
/// the input that sends it most often) reads wrong: sum over messages of all but
/// the largest count, over the total. Closer to the paper's "overlap in 0.5% of the
/// cases" than [`overlap_share`], which counts every copy of an ambiguous message.
pub fn confusable_share(counts: &ndarray::Array2<u64>) -> f64 {
    let total: u64 = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let wrong: u64 = counts
        .columns()
        .into_iter()
        .map(|c| c.sum() - c.iter().copied().max().unwrap_or(0))
        .sum();
    wrong as f64 / total as f64
}

/// The share of sent messages that are not their input's most frequent message
/// (a protocol's "stray" messages).
pub fn stray_share(counts: &ndarray::Array2<u64>) -> f64 {
    let total: u64 = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let modal: u64 = counts
        .rows()
        .into_iter()
        .map(|r| r.iter().copied().max().unwrap_or(0))
        .sum();
    (total - modal) as f64 / total as f64
}

/// A protocol matrix (input number x message) as a Markdown table; messages as bit strings.
pub fn protocol_markdown(counts: &ndarray::Array2<u64>, bits: usize) -> String {
    let mut s = String::from("| input \\ message |");
    for m in 0..counts.ncols() {
        s.push_str(&format!(" `{:0width$b}` |", m, width = bits));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(counts.ncols()));
    s.push('\n');
    for (i, row) in counts.rows().into_iter().enumerate() {
        s.push_str(&format!("| {i} |"));
        for v in row {
            s.push_str(&format!(" {v} |"));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod protocol_tests {
    use super::*;
    use crate::communication::channel::Channel;
    use crate::rng::rng_from_seed;
    use ndarray::Array2;

    /// Sends `copies` copies of each input's code word through a bit-flip channel
    /// (p = 1/2, one bit) and counts input x received message.
    fn received(code: &[&[f32]], copies: usize) -> Array2<u64> {
        let bits = code[0].len();
        let mut counts = Array2::zeros((code.len(), 1 << bits));
        let ch = Channel::BitFlip { p: 0.5, k: 1 };
        let mut rng = rng_from_seed(1);
        for (i, word) in code.iter().enumerate() {
            let m = Array2::from_shape_fn((copies, bits), |(_, b)| word[b]);
            let (out, _) = ch.forward(m.view(), bits, &mut rng);
            for r in out.rows() {
                counts[[i, crate::communication::message::message_index(r.as_slice().unwrap())]] += 1;
            }
        }
        counts
    }

    #[test]
    fn a_repetition_code_never_overlaps_after_one_flip() {
        let c = received(&[&[0.0, 0.0, 0.0], &[1.0, 1.0, 1.0]], 2000);
        assert_eq!(overlap_share(&c), 0.0);
        assert_eq!(confusable_share(&c), 0.0);
        // All four received patterns per input occur.
        assert_eq!(c.iter().filter(|&&v| v > 0).count(), 8);
    }

    #[test]
    fn a_one_bit_code_overlaps_fully() {
        let c = received(&[&[0.0], &[1.0]], 2000);
        assert_eq!(overlap_share(&c), 1.0);
        // Half the copies are flipped: a majority decoder is wrong about half the time.
        let w = confusable_share(&c);
        assert!((w - 0.5).abs() < 0.03, "{w}");
    }

    #[test]
    fn codes_one_flip_apart_overlap_partly_and_strays_count() {
        // 000 vs 100: received 000 and 100 occur for both inputs.
        let c = received(&[&[0.0, 0.0, 0.0], &[1.0, 0.0, 0.0]], 4000);
        let o = overlap_share(&c);
        // Each input: unflipped (1/2) or first-bit flip (1/6) lands on the shared pair.
        assert!((o - 2.0 / 3.0).abs() < 0.03, "{o}");
        let sent = Array2::from_shape_vec((2, 2), vec![99u64, 1, 0, 100]).unwrap();
        assert!((stray_share(&sent) - 0.005).abs() < 1e-12);
        assert!(protocol_markdown(&sent, 1).contains("| 0 | 99 | 1 |"));
    }
}
