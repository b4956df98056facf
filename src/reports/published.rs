//! The run data behind every verdict, as files committed to the repository
//! (`analysis/runs/`, schema in `analysis/README.md`).
//!
//! A *run set* is one setting's runs (the defaults, Adam lr 3e-4, ...) and is
//! two xz-compressed CSV files beside each other (xz rather than gzip: a fifth
//! smaller, so the committed run data stays under 80 MB):
//! - `<set>.points.csv.xz`: one row per run x evaluation point: `setting`,
//!   then the result table's columns ([`crate::schema::columns`]: experiment,
//!   unit, seed, iteration and every measured column), in the order the run
//!   tables are read (by path), with every value as the run table holds it;
//! - `<set>.runs.csv.xz`: one row per run: `setting`, `regime`, `binary`,
//!   `experiment`, `unit`, `seed`, the run record's `format`, the run's final-10% score
//!   (`final_return`), its final and peak EWMA amplitude, its wall time, its
//!   final protocol as sent and as received (JSON count rows) and its run key
//!   (the JSON its result depends on).
//!
//! [`export`] writes a set from a results folder; [`read`] reads sets back as
//! the frame Table 4 and the claims are computed from (optionally the first
//! `seeds` seeds of each cell), so `table4 --from` rebuilds the tables without
//! any run record; [`import`] writes the runs of a set back into a results
//! folder as records and tables (without the per-evaluation message bits,
//! which the set does not keep), so a sweep started on another machine
//! resumes where the committed set ends.

use std::collections::BTreeMap;
use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::communication::units::UnitParams;
use crate::error::{DiscoError, Result, Tabled as _};
#[cfg(doc)]
use crate::experiments::results::RECORD_FORMAT;
use crate::experiments::results::{count_matrix, RunRecord};
use crate::recording::tables::{floats, read_runs, run_schema, strings, table_paths, write_atomic};
use crate::reports::claims::{final_tenth_mean, Evidence, Protocols, RunId};
use crate::schema::{EvalPoint, ITERATION, METRICS};

/// The points file of a set: `<prefix>.points.csv.xz`.
pub fn points_path(prefix: &Path) -> PathBuf {
    PathBuf::from(format!("{}.points.csv.xz", prefix.display()))
}

/// The runs file of a set: `<prefix>.runs.csv.xz`.
pub fn runs_path(prefix: &Path) -> PathBuf {
    PathBuf::from(format!("{}.runs.csv.xz", prefix.display()))
}

/// The measured columns published to [`SIGNIFICANT`] significant digits
/// rather than exactly: continuous values whose further digits are noise
/// (about 9 compressed bytes each at full precision, 3 at six digits; a
/// 20-seed set of every experiment is then about 17 MB instead of 25). The
/// return columns, epsilon and the iteration stay exact. The committed
/// tables and verdicts are computed from the sets; when the defaults were
/// published, the tables computed from the run tables themselves were the
/// same bytes (the closing check in `CHANGELOG.md`).
pub const ROUNDED: [&str; 12] = [
    "comm_amplitude",
    "comm_amplitude_ewma",
    "eval_amplitude",
    "train_loss",
    "train_return",
    "message_entropy",
    "speaker_consistency",
    "causal_influence",
    "grad_cosine",
    "grad_bias",
    "grad_variance",
    "grad_norm",
];

/// Significant digits of the [`ROUNDED`] columns.
pub const SIGNIFICANT: usize = 6;

/// `x` to [`SIGNIFICANT`] significant digits (NaN and infinities as they are).
pub fn round_significant(x: f64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        return x;
    }
    format!("{x:.*e}", SIGNIFICANT - 1).parse().unwrap_or(x)
}

/// `df` with those of the [`ROUNDED`] columns it has at [`SIGNIFICANT`]
/// digits (as f64), as a published set holds them: a figure drawn from a
/// fresh run and one drawn from its published set read the same values, so
/// they are the same picture, byte for byte (rounding is idempotent).
pub fn at_published_precision(mut df: DataFrame) -> Result<DataFrame> {
    for name in ROUNDED {
        if df.column(name).is_err() {
            continue;
        }
        let v: Vec<f64> = floats(&df, name)?.into_iter().map(round_significant).collect();
        df.replace(name, Column::new(name.into(), v)).tabled()?;
    }
    Ok(df)
}

/// The string columns of the runs file, in order.
const RUN_STRINGS: [&str; 5] = ["setting", "regime", "binary", "experiment", "unit"];
/// Its numeric columns after `seed`, in order.
const RUN_NUMBERS: [&str; 5] = [
    "format",
    "final_return",
    "final_amplitude_ewma",
    "peak_amplitude_ewma",
    "seconds",
];
/// Its JSON columns, in order.
const RUN_JSON: [&str; 3] = ["sent_codes", "received_codes", "key"];

/// Every column of a set's runs file, in order (the book's run-set schema
/// page lists each).
pub fn runs_columns() -> Vec<&'static str> {
    RUN_STRINGS
        .iter()
        .copied()
        .chain(["seed"])
        .chain(RUN_NUMBERS)
        .chain(RUN_JSON)
        .collect()
}

/// Every column of a set's points file, in order: the set's name, then a
/// run table's columns (`disco_core::schema::columns`).
pub fn points_columns() -> Vec<&'static str> {
    std::iter::once("setting").chain(crate::schema::columns()).collect()
}

/// One published run (a row of the runs file).
#[derive(Debug, Clone)]
pub struct PublishedRun {
    /// The setting's name.
    pub setting: String,
    /// The training regime (`dial`, `rllib`).
    pub regime: String,
    /// The figure binary that trained it.
    pub binary: String,
    /// The run record's format ([`RECORD_FORMAT`] when trained by this build).
    pub format: u32,
    /// (experiment, unit, seed index).
    pub id: RunId,
    /// Final-10% score.
    pub final_return: f64,
    /// The EWMA amplitude at the last evaluation.
    pub final_amplitude_ewma: f64,
    /// The largest EWMA amplitude.
    pub peak_amplitude_ewma: f64,
    /// Wall time when trained.
    pub seconds: f64,
    /// The final protocol as sent (empty but for error correction).
    pub sent_codes: Vec<Vec<u64>>,
    /// As received.
    pub received_codes: Vec<Vec<u64>>,
    /// The run key.
    pub key: serde_json::Value,
}

/// Published sets read back.
#[derive(Debug, Clone)]
pub struct Published {
    /// Every point, in the schema's columns (no `setting`).
    pub points: DataFrame,
    /// Every run.
    pub runs: Vec<PublishedRun>,
}

/// The xz preset the sets are written at: 6, xz's default (the best ratio
/// on these sets within 0.1% of preset 9, at a seventh of its memory).
pub const XZ_PRESET: u32 = 6;

fn xz(bytes: &[u8]) -> Result<Vec<u8>> {
    // An xz stream holds no name or time: the same data gives the same bytes.
    let mut enc = xz2::write::XzEncoder::new(Vec::new(), XZ_PRESET);
    enc.write_all(bytes)
        .and_then(|_| enc.finish())
        .map_err(|e| DiscoError::Table(format!("xz: {e}")))
}

/// A set's file (`.points.csv.xz`, `.runs.csv.xz`) unpacked: its CSV bytes.
pub fn unxz(path: &Path) -> Result<Vec<u8>> {
    let file = std::fs::read(path).map_err(|e| DiscoError::io("read", path, e))?;
    let mut out = Vec::new();
    xz2::read::XzDecoder::new(file.as_slice())
        .read_to_end(&mut out)
        .map_err(|e| DiscoError::Malformed {
            path: path.to_path_buf(),
            why: format!("not an xz file: {e}"),
        })?;
    Ok(out)
}

fn csv_bytes(df: &mut DataFrame) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf).include_header(true).finish(df).tabled()?;
    Ok(buf)
}

fn read_csv(bytes: Vec<u8>, schema: Schema, path: &Path) -> Result<DataFrame> {
    CsvReadOptions::default()
        .with_has_header(true)
        .with_schema_overwrite(Some(Arc::new(schema)))
        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| DiscoError::Malformed {
            path: path.to_path_buf(),
            why: format!("not a published run file: {e}"),
        })
}

fn codes_json(rows: &[Vec<u64>]) -> String {
    serde_json::to_string(rows).expect("integers serialise")
}

/// What [`export`] wrote.
#[derive(Debug, Clone, Copy)]
pub struct Exported {
    /// Runs in the set.
    pub runs: usize,
    /// Rows of the points file.
    pub points: usize,
    /// Bytes of both files.
    pub bytes: usize,
}

/// Whether a run's point at `iteration` is kept when a set keeps every
/// `every`-th evaluation of a run evaluated every `eval_every` iterations and
/// last at `last`: the last, and each `every` evaluations before it (all of
/// them at 1). Counted in iterations, not positions, so a run imported from
/// a thinned set (its points already `every` evaluations apart) is kept
/// whole when its set is published again, and a resumed arm republishes
/// the same runs.
pub fn kept_point(iteration: usize, last: usize, eval_every: usize, every: usize) -> bool {
    last.saturating_sub(iteration)
        .is_multiple_of(every.max(1) * eval_every.max(1))
}

/// A run record's evaluation interval (its key's `train.eval_every`; 1 when absent).
fn eval_every_of(rec: &RunRecord) -> usize {
    rec.key["train"]["eval_every"].as_u64().map_or(1, |v| v as usize)
}

/// The points file of a set: every run table's rows (every `every`-th of
/// each run's, counted back from its last), labelled `setting`, the
/// [`ROUNDED`] columns to [`SIGNIFICANT`] digits, as xz-compressed CSV; and its rows.
fn points_csv_xz(paths: &[PathBuf], setting: &str, every: &dyn Fn(&str) -> usize) -> Result<(Vec<u8>, usize)> {
    let all = if paths.iter().all(|p| every(&binary_of(p)) <= 1) {
        read_runs(paths)?
    } else {
        let mut frames = Vec::with_capacity(paths.len());
        for p in paths {
            let every = every(&binary_of(p));
            let step = eval_every_of(&RunRecord::read(&p.with_extension("json"))?);
            let run = read_runs(std::slice::from_ref(p))?;
            let its: Vec<usize> = crate::recording::tables::floats(&run, crate::schema::ITERATION)?
                .into_iter()
                .map(|x| x as usize)
                .collect();
            let last = its.last().copied().unwrap_or_default();
            let mask: BooleanChunked = its.iter().map(|&i| kept_point(i, last, step, every)).collect();
            frames.push(run.filter(&mask).tabled()?);
        }
        let mut all = frames.remove(0);
        for f in &frames {
            all.vstack_mut(f).tabled()?;
        }
        all
    };
    let mut all = at_published_precision(all)?;
    let mut points = all
        .insert_column(0, Column::new("setting".into(), vec![setting; all.height()]))
        .tabled()?
        .clone();
    Ok((xz(&csv_bytes(&mut points)?)?, points.height()))
}

/// Writes the set `prefix` (`analysis/runs/defaults`) from every run of the
/// results folder `data_dir` (its `runs/<binary>/*.{csv,json}`), labelled `setting`.
pub fn export(data_dir: &Path, setting: &str, prefix: &Path) -> Result<Exported> {
    export_thinned(data_dir, setting, prefix, &|_| 1)
}

/// A run's numbers in the runs file ([`RUN_NUMBERS`]: format, score, final
/// and peak EWMA amplitude, seconds), from the points a set keeping every
/// `every`-th of them has.
fn run_numbers(rec: &RunRecord, every: usize) -> [f64; 5] {
    let last = rec.points.last().map_or(0, |q| q.iteration);
    let step = eval_every_of(rec);
    let kept: Vec<&EvalPoint> = rec
        .points
        .iter()
        .filter(|q| kept_point(q.iteration, last, step, every))
        .collect();
    let curve: Vec<(usize, f64)> = kept.iter().map(|q| (q.iteration, q.eval_return)).collect();
    let amp: Vec<f64> = kept.iter().map(|q| q.comm_amplitude_ewma).collect();
    [
        f64::from(rec.format),
        final_tenth_mean(&curve),
        amp.last().copied().unwrap_or(f64::NAN),
        amp.iter().copied().fold(f64::NAN, f64::max),
        rec.seconds,
    ]
}

/// The binary of a run table (`runs/<binary>/<unit>-seed<k>.csv`).
fn binary_of(p: &Path) -> String {
    p.parent()
        .and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// [`export`] keeping every `every(binary)`-th evaluation point of each run
/// (counted back from its last, [`kept_point`]): the divergence study's
/// Complex Matrix runs keep every second (an evaluation every 200
/// iterations), so the committed run data stays under its budget. The runs
/// file's scores and amplitudes are those of the points kept, as a reader of
/// the set computes them.
pub fn export_thinned(
    data_dir: &Path,
    setting: &str,
    prefix: &Path,
    every: &dyn Fn(&str) -> usize,
) -> Result<Exported> {
    let paths = table_paths(data_dir)?;
    if paths.is_empty() {
        return Err(DiscoError::Malformed {
            path: data_dir.to_path_buf(),
            why: "no run tables (runs/<binary>/*.csv) to publish".into(),
        });
    }
    let (points_xz, points) = points_csv_xz(&paths, setting, every)?;
    let mut cols: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    let mut seeds: Vec<i64> = Vec::new();
    let mut nums: Vec<Vec<f64>> = vec![Vec::new(); RUN_NUMBERS.len()];
    for p in &paths {
        let json = p.with_extension("json");
        let rec = RunRecord::read(&json)?;
        let key = &rec.key;
        let text_of = |k: &str| key[k].as_str().unwrap_or_default().to_string();
        let binary = binary_of(p);
        let every = every(&binary);
        let regime = key["train"]["regime"].as_str().unwrap_or("dial").to_string();
        for (c, v) in RUN_STRINGS.iter().zip([
            setting.to_string(),
            regime,
            binary,
            text_of("experiment"),
            text_of("unit"),
        ]) {
            cols.entry(c).or_default().push(v);
        }
        seeds.push(key["seed_index"].as_i64().unwrap_or_default());
        for (v, x) in nums.iter_mut().zip(run_numbers(&rec, every)) {
            v.push(x);
        }
        for (c, v) in RUN_JSON.iter().zip([
            codes_json(&rec.sent_codes),
            codes_json(&rec.received_codes),
            serde_json::to_string(key).expect("a key serialises"),
        ]) {
            cols.entry(c).or_default().push(v);
        }
    }
    let mut columns: Vec<Column> = RUN_STRINGS
        .iter()
        .map(|c| Column::new((*c).into(), cols[c].clone()))
        .collect();
    columns.push(Column::new("seed".into(), seeds));
    columns.extend(
        RUN_NUMBERS
            .iter()
            .zip(&nums)
            .map(|(c, v)| Column::new((*c).into(), v.clone())),
    );
    columns.extend(RUN_JSON.iter().map(|c| Column::new((*c).into(), cols[c].clone())));
    let mut runs = DataFrame::new_infer_height(columns).tabled()?;
    let runs_xz = xz(&csv_bytes(&mut runs)?)?;
    write_atomic(&points_path(prefix), &points_xz)?;
    write_atomic(&runs_path(prefix), &runs_xz)?;
    Ok(Exported {
        runs: runs.height(),
        points,
        bytes: points_xz.len() + runs_xz.len(),
    })
}

fn points_schema() -> Schema {
    let mut s = Schema::default();
    s.with_column("setting".into(), DataType::String);
    for (name, dtype) in run_schema().iter() {
        s.with_column(name.clone(), dtype.clone());
    }
    s
}

fn runs_schema() -> Schema {
    let mut s = Schema::default();
    for c in RUN_STRINGS {
        s.with_column(c.into(), DataType::String);
    }
    s.with_column("seed".into(), DataType::Int64);
    for c in RUN_NUMBERS {
        s.with_column(c.into(), DataType::Float64);
    }
    for c in RUN_JSON {
        s.with_column(c.into(), DataType::String);
    }
    s
}

fn parse_json<T: serde::de::DeserializeOwned>(text: &str, path: &Path, what: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| DiscoError::Malformed {
        path: path.to_path_buf(),
        why: format!("column `{what}` is not JSON of its kind: {e}"),
    })
}

/// Reads sets (each a prefix, `analysis/runs/defaults`), keeping the first
/// `seeds` seed indices of every cell if given. A run in two sets is an error.
pub fn read(prefixes: &[PathBuf], seeds: Option<usize>) -> Result<Published> {
    let mut frames = Vec::new();
    let mut runs = Vec::new();
    for prefix in prefixes {
        let pp = points_path(prefix);
        let mut df = read_csv(unxz(&pp)?, points_schema(), &pp)?;
        if let Some(n) = seeds {
            df = df.lazy().filter(col("seed").lt(lit(n as i64))).collect().tabled()?;
        }
        let want: Vec<&str> = crate::schema::columns();
        let df = df.select(want.iter().copied()).map_err(|e| DiscoError::Malformed {
            path: pp.clone(),
            why: format!("missing a result column: {e}"),
        })?;
        frames.push(df.lazy());
        let rp = runs_path(prefix);
        let t = read_csv(unxz(&rp)?, runs_schema(), &rp)?;
        let text: Vec<Vec<String>> = RUN_STRINGS
            .iter()
            .chain(RUN_JSON.iter())
            .map(|c| strings(&t, c))
            .collect::<Result<_>>()?;
        let nums: Vec<Vec<f64>> = RUN_NUMBERS.iter().map(|c| floats(&t, c)).collect::<Result<_>>()?;
        let seed = floats(&t, "seed")?;
        for (i, x) in seed.iter().enumerate() {
            if !x.is_finite() || nums[0][i].is_nan() {
                return Err(DiscoError::Malformed {
                    path: rp.clone(),
                    why: format!("row {} has no seed or format", i + 1),
                });
            }
        }
        for i in 0..t.height() {
            if seeds.is_some_and(|n| seed[i] as usize >= n) {
                continue;
            }
            runs.push(PublishedRun {
                setting: text[0][i].clone(),
                regime: text[1][i].clone(),
                binary: text[2][i].clone(),
                format: nums[0][i] as u32,
                id: (text[3][i].clone(), text[4][i].clone(), seed[i] as usize),
                final_return: nums[1][i],
                final_amplitude_ewma: nums[2][i],
                peak_amplitude_ewma: nums[3][i],
                seconds: nums[4][i],
                sent_codes: parse_json(&text[5][i], &rp, "sent_codes")?,
                received_codes: parse_json(&text[6][i], &rp, "received_codes")?,
                key: parse_json(&text[7][i], &rp, "key")?,
            });
        }
    }
    let mut seen = BTreeMap::new();
    for r in &runs {
        if let Some(other) = seen.insert(r.id.clone(), r.setting.clone()) {
            return Err(DiscoError::Table(format!(
                "run {:?} is in two published sets (settings `{other}` and `{}`): judge one setting at a time",
                r.id, r.setting
            )));
        }
    }
    let points = concat(frames, UnionArgs::default()).tabled()?.collect().tabled()?;
    Ok(Published { points, runs })
}

impl Published {
    /// The error-correction runs' protocols (sent, received) by run (the
    /// only ones a claim reads).
    pub fn protocols(&self) -> Result<Protocols> {
        let mut out = BTreeMap::new();
        for r in self.runs.iter().filter(|r| r.id.0 == "error_correction") {
            let p = PathBuf::from(format!("published run {:?}", r.id));
            out.insert(
                r.id.clone(),
                (count_matrix(&r.sent_codes, &p)?, count_matrix(&r.received_codes, &p)?),
            );
        }
        Ok(out)
    }

    /// The claims' evidence from these runs, with the units' response histograms at `params`.
    pub fn evidence(&self, params: UnitParams) -> Result<Evidence> {
        Evidence::of_frame(&self.points, &self.protocols()?, params)
    }
}

/// Writes every published run that `out_dir` lacks as a run record and
/// table (`<out_dir>/data/runs/<binary>/<unit>-seed<k>.{json,csv}`), so a
/// sweep there finds it; returns how many were written. The record has no
/// message bits (the set does not keep them).
pub fn import(p: &Published, out_dir: &Path) -> Result<usize> {
    let (e, u) = (strings(&p.points, "experiment")?, strings(&p.points, "unit")?);
    let (s, it) = (floats(&p.points, "seed")?, floats(&p.points, ITERATION)?);
    let metrics: Vec<Vec<f64>> = METRICS
        .iter()
        .map(|m| floats(&p.points, m.column))
        .collect::<Result<_>>()?;
    let mut points: BTreeMap<RunId, Vec<EvalPoint>> = BTreeMap::new();
    for i in 0..p.points.height() {
        // Every value as the set has it, NaN and infinities included.
        let mut q = EvalPoint::zero(it[i] as usize);
        for (m, v) in METRICS.iter().zip(&metrics) {
            (m.set)(&mut q, v[i]);
        }
        points
            .entry((e[i].clone(), u[i].clone(), s[i] as usize))
            .or_default()
            .push(q);
    }
    let mut written = 0;
    for r in &p.runs {
        let dir = out_dir.join("data").join("runs").join(&r.binary);
        let stem = format!("{}-seed{}", r.id.1, r.id.2);
        let record = crate::experiments::results::record_path(&dir, &stem);
        if record.exists() {
            continue;
        }
        let pts = points.get(&r.id).cloned().unwrap_or_default();
        let rec = RunRecord {
            // The format it was trained with: a sweep refuses an older one.
            format: r.format,
            key: r.key.clone(),
            points: pts.clone(),
            sent_codes: r.sent_codes.clone(),
            received_codes: r.received_codes.clone(),
            messages: Vec::new(),
            seconds: r.seconds,
        };
        let mut table = crate::recording::tables::frame(&[crate::recording::tables::RunTable {
            experiment: &r.id.0,
            unit: &r.id.1,
            seed: r.id.2,
            points: &pts,
        }])?;
        crate::recording::tables::write_json(&record, &rec)?;
        crate::recording::tables::write_csv(&dir.join(format!("{stem}.csv")), &mut table)?;
        written += 1;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thinned set keeps each run's last point and every k-th before it;
    /// k = 1 keeps all. The divergence study's arms thin the Complex Matrix only.
    #[test]
    fn thinning_keeps_the_last_point_and_every_kth_before_it() {
        // A run evaluated every 100 iterations, points at 100 ... 1,000.
        let kept = |its: &[usize], k| -> Vec<usize> {
            let last = *its.last().unwrap();
            its.iter().copied().filter(|&i| kept_point(i, last, 100, k)).collect()
        };
        let fresh: Vec<usize> = (1..=10).map(|i| i * 100).collect();
        assert_eq!(kept(&fresh, 2), [200, 400, 600, 800, 1000]);
        assert_eq!(kept(&fresh[..7], 3), [100, 400, 700]);
        assert_eq!(kept(&fresh[..4], 1), [100, 200, 300, 400]);
        // Published again (a resumed arm imports its thinned runs), a thinned
        // run is kept whole: thinning twice is thinning once.
        let once = kept(&fresh, 2);
        assert_eq!(kept(&once, 2), once);
        assert_eq!(crate::experiments::arms::thin("fig7_complex_matrix"), 2);
        assert_eq!(crate::experiments::arms::thin("fig9_speaker_listener"), 1);
    }
}
