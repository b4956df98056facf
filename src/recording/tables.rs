//! Result tables on disk: the tidy frame of runs ([`frame`]), atomic writes
//! of CSV and JSON, and reading run tables back, checked against the schema.
//!
//! A training binary writes a tidy table, one row per evaluation point
//! (columns [`crate::schema::columns`]); every write goes to a temporary file
//! that is renamed into place, so a table is whole or absent. The statistics
//! over these tables live in [`crate::reports::analysis`].

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use polars::prelude::*;

use crate::error::{DiscoError, Result, Tabled as _};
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
    DataFrame::new_infer_height(cols).tabled()
}

pub use disco_core::io::{write_atomic, write_json, TEMP_SUFFIX};

/// Writes a frame as CSV, atomically.
pub fn write_csv(path: &Path, df: &mut DataFrame) -> Result<()> {
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf).include_header(true).finish(df).tabled()?;
    write_atomic(path, &buf)
}

/// Writes (atomically) the tables at `paths` one after another as one table
/// at `out`: the first one's header, then every table's rows. Each must have
/// that header; as every value's text depends only on itself, the result is
/// byte for byte the table of all their rows ([`write_csv`] of their
/// [`frame`]), without holding more than the text.
pub fn concat_csv(paths: &[PathBuf], out: &Path) -> Result<()> {
    // Streamed: one run table in memory at a time.
    let mut failure: Option<DiscoError> = None;
    let written = disco_core::io::write_atomic_with(out, |w| {
        let mut header: Option<Vec<u8>> = None;
        for (i, p) in paths.iter().enumerate() {
            if i == paths.len() / 2 {
                disco_core::io::fault_point("write");
            }
            match to_append(p, &mut header) {
                Ok((bytes, from)) => std::io::Write::write_all(w, &bytes[from..])?,
                Err(e) => {
                    failure = Some(e);
                    return Err(std::io::Error::other("a run table cannot be appended"));
                }
            }
        }
        if paths.is_empty() {
            disco_core::io::fault_point("write");
        }
        Ok(())
    });
    match failure {
        Some(e) => Err(e),
        None => written,
    }
}

/// The table at `p` and where its part of the whole table starts: its header
/// too if it is the first (`header` unset, then set to it), its rows only if
/// its header is `header`, else an error.
fn to_append(p: &Path, header: &mut Option<Vec<u8>>) -> Result<(Vec<u8>, usize)> {
    let mut bytes = fs::read(p).map_err(|e| DiscoError::io("read", p, e))?;
    if bytes.is_empty() {
        return Err(DiscoError::Malformed {
            path: p.to_path_buf(),
            why: "an empty run table".into(),
        });
    }
    if bytes.last() != Some(&b'\n') {
        bytes.push(b'\n');
    }
    let end = bytes.iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| i + 1);
    let head = &bytes[..end];
    match header {
        None => {
            *header = Some(head.to_vec());
            Ok((bytes, 0))
        }
        Some(h) if h.as_slice() == head => Ok((bytes, end)),
        Some(_) => Err(DiscoError::Malformed {
            path: p.to_path_buf(),
            why: "its header differs from the other run tables'".into(),
        }),
    }
}

/// Reads one result table, checking that it has the columns [`crate::reports::analysis::table4`] needs.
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

/// Every run table of the folders ([`table_paths`] of each); none at all is
/// an error naming the first folder.
pub fn run_tables(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for d in dirs {
        paths.extend(table_paths(d)?);
    }
    if paths.is_empty() {
        return Err(DiscoError::Malformed {
            path: dirs.first().cloned().unwrap_or_default(),
            why: "no run tables (runs/<binary>/*.csv) in this folder: run a figure binary or `reproduce` first".into(),
        });
    }
    Ok(paths)
}

/// A run's (experiment, unit, seed) and its rows in a frame.
pub type RunSpan = ((String, String, i64), std::ops::Range<usize>);

/// The runs of a frame of runs ([`read_runs`]) as they lie in it: each
/// (experiment, unit, seed) with the range of its contiguous rows, in frame
/// order (a run split in two places is two spans). The labels are read in
/// place: a frame of every run has half a million rows, and a string per row
/// would double its size.
pub fn run_spans(t: &DataFrame) -> Result<Vec<RunSpan>> {
    let label = |name: &str| -> Result<StringChunked> { Ok(t.column(name).tabled()?.str().tabled()?.clone()) };
    let (e, u) = (label("experiment")?, label("unit")?);
    let seed = floats(t, "seed")?;
    let mut spans: Vec<RunSpan> = Vec::new();
    for (i, (ei, ui)) in e.iter().zip(u.iter()).enumerate() {
        let (ei, ui, si) = (ei.unwrap_or_default(), ui.unwrap_or_default(), seed[i] as i64);
        match spans.last_mut() {
            Some(((a, b, c), r)) if a == ei && b == ui && *c == si => r.end = i + 1,
            _ => spans.push(((ei.to_string(), ui.to_string(), si), i..i + 1)),
        }
    }
    Ok(spans)
}

/// The run tables of the folders ([`run_tables`]) grouped by cell: figure
/// (their `runs/<binary>/` folder's name, the same name in several folders
/// in one group) and unit (the `<unit>-seed<k>.csv` file name's), groups in
/// order of first appearance, each in path order. What reads every run one
/// cell at a time reads these, so a cell's seeds are the most it holds in
/// memory (Table 4's rows, the claims' cells and the figures' curves are
/// each a cell's).
pub fn run_tables_by_cell(dirs: &[PathBuf]) -> Result<Vec<Vec<PathBuf>>> {
    Ok(group_by_cell(run_tables(dirs)?))
}

/// Run tables grouped by (figure folder, unit), groups in order of first
/// appearance, each in the given order ([`run_tables_by_cell`]).
pub fn group_by_cell(paths: Vec<PathBuf>) -> Vec<Vec<PathBuf>> {
    let mut groups: Vec<((std::ffi::OsString, String), Vec<PathBuf>)> = Vec::new();
    for p in paths {
        let figure = p
            .parent()
            .and_then(|d| d.file_name())
            .unwrap_or_default()
            .to_os_string();
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let unit = stem.rsplit_once("-seed").map_or(stem.clone(), |(u, _)| u.to_string());
        let cell = (figure, unit);
        match groups.iter_mut().find(|g| g.0 == cell) {
            Some(g) => g.1.push(p),
            None => groups.push((cell, vec![p])),
        }
    }
    groups.into_iter().map(|g| g.1).collect()
}

/// A string column's values (empty cells as "").
pub fn strings(t: &DataFrame, name: &str) -> Result<Vec<String>> {
    let c = t.column(name).tabled()?.str().tabled()?.clone();
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or_default().to_string()).collect())
}

pub(crate) fn floats(t: &DataFrame, name: &str) -> Result<Vec<f64>> {
    let c = t.column(name).tabled()?.cast(&DataType::Float64).tabled()?;
    let c = c.f64().tabled()?;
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

/// The schema's column types, for scanning run tables: labels as strings,
/// seed and iteration as integers, every metric as a float.
pub(crate) fn run_schema() -> Schema {
    let mut schema = Schema::default();
    for name in columns() {
        let dtype = match name {
            "experiment" | "unit" => DataType::String,
            "seed" | ITERATION => DataType::Int64,
            _ => DataType::Float64,
        };
        schema.with_column(name.into(), dtype);
    }
    schema
}

/// The column naming each row's file in a scan.
const SOURCE: &str = "source_file";

/// One frame-of-runs table (a figure's CSV) read one unit's rows at a time,
/// with [`read_runs`]'s checks, so that neither the whole table nor its
/// file's mapping is ever in memory at once (a 20-seed Complex Matrix table
/// is 27 MB): the file is read line by line, once for its units and once per
/// unit for that unit's rows, each parsed alone. `each` gets every unit's
/// rows, in unit order, in the table's row order.
pub fn for_each_unit(path: &Path, mut each: impl FnMut(DataFrame) -> Result<()>) -> Result<()> {
    use std::io::BufRead as _;
    let malformed = |why: String| DiscoError::Malformed {
        path: path.to_path_buf(),
        why,
    };
    let lines = || -> Result<std::io::Lines<std::io::BufReader<fs::File>>> {
        let file = fs::File::open(path).map_err(|e| DiscoError::io("read", path, e))?;
        Ok(std::io::BufReader::new(file).lines())
    };
    let read_err = |e: std::io::Error| DiscoError::io("read", path, e);
    let header = lines()?.next().transpose().map_err(read_err)?.unwrap_or_default();
    let Some(at) = header.split(',').position(|c| c == "unit") else {
        return Err(malformed("no `unit` column".into()));
    };
    // (Our tables quote nothing; a quoted field would shift the columns.)
    let unit_of = |line: &str| -> Result<String> {
        match line.split(',').nth(at) {
            Some(u) if !line.contains('"') => Ok(u.to_string()),
            Some(_) => Err(malformed("a quoted field: a run table quotes nothing".into())),
            None => Err(malformed(format!("a row without its `unit` column: `{line}`"))),
        }
    };
    let mut units = std::collections::BTreeSet::new();
    for line in lines()?.skip(1) {
        units.insert(unit_of(&line.map_err(read_err)?)?);
    }
    if units.is_empty() {
        return Err(malformed("no rows".into()));
    }
    for unit in units {
        let mut text = format!("{header}\n").into_bytes();
        for line in lines()?.skip(1) {
            let line = line.map_err(read_err)?;
            if unit_of(&line)? == unit {
                text.extend_from_slice(line.as_bytes());
                text.push(b'\n');
            }
        }
        let df = CsvReadOptions::default()
            .with_has_header(true)
            .with_schema_overwrite(Some(Arc::new(run_schema())))
            .into_reader_with_file_handle(std::io::Cursor::new(text))
            .finish()
            .and_then(|df| {
                let mut cols = summary_columns();
                cols.push(lit(path.to_string_lossy().into_owned()).alias(SOURCE));
                df.lazy().select(cols).collect()
            })
            .map_err(|e| malformed(e.to_string()))?;
        check_scanned(&df, &[path.to_path_buf()])?;
        each(df.drop(SOURCE).tabled()?)?;
    }
    Ok(())
}

/// Reads run tables into one frame of the schema's columns, in one lazy scan
/// of every file. A file that does not fit the schema, has empty cells or no
/// rows is an error naming it (the scan's failure is diagnosed file by file
/// with [`read_table`]); the same run (experiment, unit, seed) in two files is
/// an error naming both.
pub fn read_runs(paths: &[PathBuf]) -> Result<DataFrame> {
    if paths.is_empty() {
        return Err(DiscoError::Table("no run tables to read".into()));
    }
    let sources: Vec<PlRefPath> = paths
        .iter()
        .map(|p| PlRefPath::try_from_path(p))
        .collect::<PolarsResult<_>>()
        .tabled()?;
    let scan = LazyCsvReader::new_paths(sources.into_iter().collect())
        .with_glob(false)
        .with_has_header(true)
        .with_dtype_overwrite(Some(Arc::new(run_schema())))
        .with_include_file_paths(Some(SOURCE.into()))
        .finish()
        .and_then(|lf| {
            let mut cols = summary_columns();
            cols.push(col(SOURCE).cast(DataType::String));
            lf.select(cols).collect()
        });
    let df = match scan {
        Ok(df) => df,
        Err(e) => {
            // Name the file that does not fit; the scan's own message otherwise.
            for p in paths {
                read_table(p)?;
            }
            return Err(DiscoError::Table(e.to_string()));
        }
    };
    check_scanned(&df, paths)?;
    df.drop(SOURCE).tabled()
}

/// What [`read_table`] checks of one file, on a scan of many: no empty cells
/// (but a training return, which is NaN until an episode ends), every file
/// has rows, and no run is in two files.
fn check_scanned(df: &DataFrame, paths: &[PathBuf]) -> Result<()> {
    // (The file names are read per row only to name a bad file: a frame of
    // every run has half a million rows.)
    let files = df.column(SOURCE).tabled()?.str().tabled()?;
    let malformed = |file: &str, why: String| DiscoError::Malformed {
        path: PathBuf::from(file),
        why,
    };
    for name in columns().into_iter().filter(|&c| c != "train_return") {
        let c = df.column(name).tabled()?;
        if c.null_count() == 0 {
            continue;
        }
        if let Some(i) = (0..c.len()).find(|&i| c.get(i).is_ok_and(|v| v.is_null())) {
            let file = files.get(i).unwrap_or_default();
            return Err(malformed(file, format!("column `{name}` has empty cells")));
        }
    }
    let seen: std::collections::BTreeSet<&str> = files.iter().flatten().collect();
    if let Some(p) = paths.iter().find(|p| !seen.contains(p.to_string_lossy().as_ref())) {
        return Err(malformed(&p.to_string_lossy(), "no rows".into()));
    }
    let runs = df
        .clone()
        .lazy()
        .group_by([col("experiment"), col("unit"), col("seed")])
        .agg([
            col(SOURCE).n_unique().alias("files"),
            col(SOURCE).min().alias("first"),
            col(SOURCE).max().alias("second"),
        ])
        .filter(col("files").gt(lit(1)))
        .sort(["first"], SortMultipleOptions::default())
        .collect()
        .tabled()?;
    if runs.height() > 0 {
        let (e, u, s) = (
            strings(&runs, "experiment")?,
            strings(&runs, "unit")?,
            floats(&runs, "seed")?,
        );
        let (first, second) = (strings(&runs, "first")?, strings(&runs, "second")?);
        return Err(malformed(
            &second[0],
            format!(
                "run {} / {} / seed {} is also in `{}`: merge folders that hold disjoint runs (shards of one sweep)",
                e[0], u[0], s[0], first[0]
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(points: usize) -> DataFrame {
        let pts: Vec<EvalPoint> = (1..=points).map(EvalPoint::zero).collect();
        frame(&[RunTable {
            experiment: "x",
            unit: "ste",
            seed: 0,
            points: &pts,
        }])
        .unwrap()
    }

    /// `n` evaluation points every 10 iterations whose text is not trivial:
    /// returns scaled by `scale`, an infinite bias (2nd), a NaN cosine (3rd)
    /// and a tiny bias (1e-300 times `scale`) elsewhere.
    fn varied_points(n: usize, scale: f64) -> Vec<EvalPoint> {
        (1..=n)
            .map(|i| {
                let mut p = EvalPoint::zero(i * 10);
                p.eval_return = scale * i as f64 / 3.0;
                p.grad_bias = if i == 2 { f64::INFINITY } else { 1e-300 * scale };
                p.grad_cosine = if i == 3 { f64::NAN } else { -0.1 };
                p
            })
            .collect()
    }

    /// The run tables one after another are byte for byte the table of all
    /// their rows (what the whole figure's table was before), infinities,
    /// NaN and a table without its final newline included; an empty table
    /// is an error naming it.
    #[test]
    fn concatenated_run_tables_are_the_table_of_all_their_rows() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (varied_points(4, 1.0), varied_points(4, -7.5));
        let run = |unit, seed, points| RunTable {
            experiment: "x",
            unit,
            seed,
            points,
        };
        let (pa, pb) = (dir.path().join("ste-seed0.csv"), dir.path().join("dru-seed1.csv"));
        write_csv(&pa, &mut frame(&[run("ste", 0, &a)]).unwrap()).unwrap();
        write_csv(&pb, &mut frame(&[run("dru", 1, &b)]).unwrap()).unwrap();
        let whole = dir.path().join("whole.csv");
        write_csv(&whole, &mut frame(&[run("ste", 0, &a), run("dru", 1, &b)]).unwrap()).unwrap();
        let joined = dir.path().join("joined.csv");
        concat_csv(&[pa.clone(), pb.clone()], &joined).unwrap();
        let expected = fs::read(&whole).unwrap();
        assert_eq!(fs::read(&joined).unwrap(), expected);
        let text = fs::read(&pa).unwrap();
        fs::write(&pa, &text[..text.len() - 1]).unwrap();
        concat_csv(&[pa.clone(), pb.clone()], &joined).unwrap();
        assert_eq!(fs::read(&joined).unwrap(), expected, "a missing final newline");
        fs::write(&pa, b"").unwrap();
        let e = concat_csv(&[pa, pb], &joined).unwrap_err().to_string();
        assert!(e.contains("ste-seed0.csv") && e.contains("empty"), "{e}");
    }

    /// A table read one unit at a time gives each unit's rows as the whole
    /// table read at once has them (values, infinities and NaN, in row
    /// order, its rows not contiguous included), in unit order; a table
    /// with no rows, with an empty cell or without a needed column is an
    /// error naming it, as a whole read is; an error of `each` is returned.
    #[test]
    fn a_table_read_unit_by_unit_is_the_whole_table_split_by_unit() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (varied_points(5, 1.0), varied_points(5, -7.5), varied_points(5, 2.0));
        let run = |unit, seed, points| RunTable {
            experiment: "x",
            unit,
            seed,
            points,
        };
        let whole = dir.path().join("whole.csv");
        // ste, dru, ste again: a unit's rows in two places.
        write_csv(
            &whole,
            &mut frame(&[run("ste", 0, &a), run("dru", 0, &b), run("ste", 1, &c)]).unwrap(),
        )
        .unwrap();
        let all = read_runs(std::slice::from_ref(&whole)).unwrap();
        let mut seen = Vec::new();
        for_each_unit(&whole, |df| {
            let unit = strings(&df, "unit")?[0].clone();
            let want = all
                .clone()
                .lazy()
                .filter(col("unit").eq(lit(unit.clone())))
                .collect()
                .tabled()?;
            assert_eq!(df.height(), want.height(), "{unit}");
            for name in df.get_column_names() {
                let (x, y) = (df.column(name).unwrap(), want.column(name).unwrap());
                assert_eq!(format!("{x:?}"), format!("{y:?}"), "{unit}: {name}");
            }
            seen.push(unit);
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, ["dru", "ste"]);
        let e = for_each_unit(&whole, |_| Err(DiscoError::Table("stop here".into()))).unwrap_err();
        assert!(e.to_string().contains("stop here"), "{e}");
        let text = fs::read_to_string(&whole).unwrap();
        let header = text.lines().next().unwrap().to_string();
        let bad = dir.path().join("bad.csv");
        for (contents, why) in [
            (format!("{header}\n"), "no rows"),
            (text.replacen(",ste,0,10,", ",ste,0,,", 1), "empty cells"),
            (text.replace("eval_return", "return_at_eval"), "eval_return"),
            (text.replacen("unit", "arm", 1), "no `unit` column"),
            (format!("{text}x\n"), "without its `unit` column"),
            (text.replacen(",ste,", ",\"ste\",", 1), "quoted"),
        ] {
            fs::write(&bad, contents).unwrap();
            let e = for_each_unit(&bad, |_| Ok(())).unwrap_err().to_string();
            assert!(e.contains("bad.csv") && e.contains(why), "{why}: {e}");
        }
        let e = for_each_unit(&dir.path().join("absent.csv"), |_| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("absent.csv"), "{e}");
    }

    /// One scan reads many files; a file without rows, or with an empty
    /// cell, is an error naming that file (and the column).
    #[test]
    fn a_scan_names_the_file_without_rows_or_with_empty_cells() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good.csv");
        write_csv(&good, &mut table(3)).unwrap();
        let other = dir.path().join("other.csv");
        let mut t = table(2);
        t.apply("seed", |c| c + 1u32).unwrap();
        write_csv(&other, &mut t).unwrap();
        let df = read_runs(&[good.clone(), other.clone()]).unwrap();
        assert_eq!(df.height(), 5);
        let names: Vec<String> = df.get_column_names().iter().map(|n| n.to_string()).collect();
        assert_eq!(names, columns());

        let empty = dir.path().join("empty.csv");
        write_csv(&empty, &mut table(0)).unwrap();
        let e = read_runs(&[good.clone(), empty]).unwrap_err().to_string();
        assert!(e.contains("empty.csv") && e.contains("no rows"), "{e}");

        let holes = dir.path().join("holes.csv");
        let text = std::fs::read_to_string(&good).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        lines[2] = lines[2].replacen(",0.0,", ",,", 1);
        std::fs::write(&holes, lines.join("\n") + "\n").unwrap();
        let e = read_runs(&[other, holes]).unwrap_err().to_string();
        assert!(e.contains("holes.csv") && e.contains("empty cells"), "{e}");
    }
}
