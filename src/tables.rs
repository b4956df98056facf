//! Result tables on disk: the tidy frame of runs ([`frame`]), atomic writes
//! of CSV and JSON, and reading run tables back, checked against the schema.
//!
//! A training binary writes a tidy table, one row per evaluation point
//! (columns [`crate::schema::columns`]); every write goes to a temporary file
//! that is renamed into place, so a table is whole or absent. The statistics
//! over these tables live in [`crate::analysis`].

use std::fs;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use serde::Serialize;

use crate::error::{DiscoError, Result};
use crate::schema::{columns, EvalPoint, ITERATION, METRICS, RUN_COLUMNS};

/// One run's evaluation points, labelled.
#[derive(Debug, Clone)]
pub struct RunTable<'a> {
    /// Experiment name (`complex_matrix`).
    pub experiment: &'a str,
    /// Unit name (`st-dru`), or a baseline's name.
    pub unit: &'a str,
    /// Seed index (0-based).
    pub seed: usize,
    /// The points.
    pub points: &'a [EvalPoint],
}

/// Builds the tidy frame of several runs: the columns of [`crate::schema::columns`].
pub fn frame(runs: &[RunTable<'_>]) -> Result<DataFrame> {
    let mut experiment = Vec::new();
    let mut unit = Vec::new();
    let mut seed = Vec::new();
    let mut iteration = Vec::new();
    let mut metrics: Vec<Vec<f64>> = vec![Vec::new(); METRICS.len()];
    for r in runs {
        for p in r.points {
            experiment.push(r.experiment.to_string());
            unit.push(r.unit.to_string());
            seed.push(r.seed as u32);
            iteration.push(p.iteration as u64);
            for (c, m) in metrics.iter_mut().zip(METRICS) {
                c.push((m.get)(p));
            }
        }
    }
    let mut cols = vec![
        Column::new(RUN_COLUMNS[0].into(), experiment),
        Column::new(RUN_COLUMNS[1].into(), unit),
        Column::new(RUN_COLUMNS[2].into(), seed),
        Column::new(ITERATION.into(), iteration),
    ];
    cols.extend(
        METRICS
            .iter()
            .zip(metrics)
            .map(|(m, v)| Column::new(m.column.into(), v)),
    );
    Ok(DataFrame::new_infer_height(cols)?)
}

/// The suffix of the temporary files atomic writes go through
/// (`<name>.<random>.tmp`, beside the target): never a result.
pub const TEMP_SUFFIX: &str = ".tmp";

/// Writes `bytes` to `path` atomically: a temporary file in the same folder
/// (`tempfile`), then renamed into place, so the file is whole or absent.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d,
        None => Path::new("."),
    };
    fs::create_dir_all(dir).map_err(|e| DiscoError::io("create folder", dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!("{name}."))
        .suffix(TEMP_SUFFIX)
        .tempfile_in(dir)
        .map_err(|e| DiscoError::io("create a temporary file in", dir, e))?;
    tmp.write_all(bytes)
        .map_err(|e| DiscoError::io("write", tmp.path().to_path_buf(), e))?;
    tmp.persist(path)
        .map_err(|e| DiscoError::io("move into place", path, e.error))?;
    Ok(())
}

/// Writes a frame as CSV, atomically.
pub fn write_csv(path: &Path, df: &mut DataFrame) -> Result<()> {
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf).include_header(true).finish(df)?;
    write_atomic(path, &buf)
}

/// Writes a value as pretty JSON, atomically (resolved configs).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(|e| DiscoError::Table(e.to_string()))?;
    write_atomic(path, json.as_bytes())
}

/// Reads one result table, checking that it has the columns [`table4`] needs.
pub fn read_table(path: &Path) -> Result<DataFrame> {
    let malformed = |why: String| DiscoError::Malformed {
        path: path.to_path_buf(),
        why,
    };
    fs::metadata(path).map_err(|e| DiscoError::io("read", path, e))?;
    let df = CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(None)
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .and_then(|r| r.finish())
        .map_err(|e| malformed(e.to_string()))?;
    let expected = columns();
    for name in &expected {
        let numeric = !RUN_COLUMNS[..2].contains(name);
        let c = df
            .column(name)
            .map_err(|_| malformed(format!("no `{name}` column (expected columns {expected:?})")))?;
        if numeric && !c.dtype().is_primitive_numeric() {
            return Err(malformed(format!("column `{name}` is not numeric ({})", c.dtype())));
        }
        if *name != "train_return" && c.null_count() > 0 {
            return Err(malformed(format!("column `{name}` has empty cells")));
        }
    }
    if df.height() == 0 {
        return Err(malformed("no rows".into()));
    }
    Ok(df)
}

/// Every run table `<dir>/runs/<binary>/*.csv`, sorted by path. A missing `dir`
/// is an error; a `dir` without runs gives none.
pub fn table_paths(dir: &Path) -> Result<Vec<PathBuf>> {
    fs::read_dir(dir).map_err(|e| DiscoError::io("read folder", dir, e))?;
    let runs = dir.join("runs");
    let mut v = Vec::new();
    let Ok(binaries) = fs::read_dir(&runs) else {
        return Ok(v);
    };
    for b in binaries.flatten().map(|e| e.path()).filter(|p| p.is_dir()) {
        let rd = fs::read_dir(&b).map_err(|e| DiscoError::io("read folder", &b, e))?;
        v.extend(
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "csv") && p.is_file()),
        );
    }
    v.sort();
    Ok(v)
}

/// A string column's values (empty cells as "").
pub fn strings_of(t: &DataFrame, name: &str) -> Result<Vec<String>> {
    strings(t, name)
}

pub(crate) fn strings(t: &DataFrame, name: &str) -> Result<Vec<String>> {
    let c = t.column(name)?.str()?.clone();
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or_default().to_string()).collect())
}

pub(crate) fn floats(t: &DataFrame, name: &str) -> Result<Vec<f64>> {
    let c = t.column(name)?.cast(&DataType::Float64)?;
    let c = c.f64()?;
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect())
}

/// The columns every summary reads, cast to one type each.
pub(crate) fn summary_columns() -> Vec<Expr> {
    let mut v = vec![
        col("experiment").cast(DataType::String),
        col("unit").cast(DataType::String),
        col("seed").cast(DataType::Int64),
        col(ITERATION).cast(DataType::Int64),
    ];
    v.extend(METRICS.iter().map(|m| col(m.column).cast(DataType::Float64)));
    v
}

/// Reads run tables (each checked by [`read_table`]) into one frame of the
/// schema's columns; the same run (experiment, unit, seed) in two files is an
/// error naming both.
pub fn read_runs(paths: &[PathBuf]) -> Result<DataFrame> {
    let mut all: Option<DataFrame> = None;
    let mut seen: std::collections::BTreeMap<(String, String, i64), PathBuf> = Default::default();
    for p in paths {
        let df = read_table(p)?.lazy().select(summary_columns()).collect()?;
        let runs = df
            .clone()
            .lazy()
            .select([col("experiment"), col("unit"), col("seed")])
            .unique(None, UniqueKeepStrategy::First)
            .collect()?;
        let (e, u, s) = (
            strings(&runs, "experiment")?,
            strings(&runs, "unit")?,
            floats(&runs, "seed")?,
        );
        for i in 0..runs.height() {
            let key = (e[i].clone(), u[i].clone(), s[i] as i64);
            if let Some(first) = seen.insert(key.clone(), p.clone()) {
                return Err(DiscoError::Malformed {
                    path: p.clone(),
                    why: format!(
                        "run {} / {} / seed {} is also in `{}`: merge folders that hold disjoint runs (shards of one sweep)",
                        key.0,
                        key.1,
                        key.2,
                        first.display()
                    ),
                });
            }
        }
        match &mut all {
            None => all = Some(df),
            Some(a) => {
                a.vstack_mut(&df)?;
            }
        }
    }
    all.ok_or_else(|| DiscoError::Table("no run tables to read".into()))
}
