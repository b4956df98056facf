//! Finished runs on disk: what makes a sweep resumable and shardable.
//!
//! Each finished run of a sweep leaves, in `<out>/data/runs/<binary>/`:
//! 1. `<unit>-seed<k>.json`: a [`RunRecord`] with the run's [`RunKey`] (everything
//!    its result depends on: experiment, unit, seed, environment, trainer config),
//!    its evaluation points and its final protocol counts. It is the run's commit
//!    marker: written atomically once the run is complete (after its networks).
//! 2. `<unit>-seed<k>.csv`: the same points as a tidy table for polars (`table4`),
//!    written atomically after the record, so a table exists only for a committed run.
//!
//! A sweep looks each of its runs up first ([`lookup`]): a record with the same
//! key is loaded instead of trained; a record with a different key is an
//! [`DiscoError::Incompatible`] error before anything is trained or written
//! (unless the user asks to overwrite). A run killed in flight leaves at most a
//! `*.tmp` file (removed by the next sweep: [`remove_stale_temporaries`]),
//! never a partial result file.
//!
//! [`Shard`] cuts a sweep into N disjoint slices (job index mod N), so a job
//! array can split it; the slices' records land in the same folder and the union
//! is the whole sweep.

use std::fs;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use crate::error::{DiscoError, Result};
use crate::schema::EvalPoint;

/// Format version of [`RunRecord`].
/// 3: the units' `sigma` and `tau` are top-level fields of the trainer config in
/// the key (format 2 nested them under `unit`); the numbers are the same.
/// 4: the numbers changed (the speed issue): products are our kernels' FMA
/// chains, sigmoid and ln are our own, Gumbel noise comes from 23 uniform bits
/// and the bit-flip channel draws its positions by a partial shuffle; a format
/// 3 run is not what this build would train.
/// 5: the train/eval gap and the gradient diagnostics are columns
/// (`eval_train_mode_return`, `grad_*`); they draw from streams of their own,
/// so every other number of a format 4 run is unchanged.
pub const RECORD_FORMAT: u32 = 5;

/// Everything a run's result depends on, as JSON (compared field by field).
pub type RunKey = serde_json::Value;

/// A finished run as committed to disk.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// [`RECORD_FORMAT`].
    pub format: u32,
    /// What the result depends on.
    pub key: RunKey,
    /// The evaluation points, in order.
    pub points: Vec<EvalPoint>,
    /// counts\[observation\]\[message\] as sent, from the final protocol episodes.
    pub sent_codes: Vec<Vec<u64>>,
    /// counts\[observation\]\[message\] as received.
    pub received_codes: Vec<Vec<u64>>,
    /// At each evaluation point, the messages of its first episodes, one string
    /// of `0`/`1` per (episode, agent) row, bit 0 first.
    pub messages: Vec<Vec<String>>,
    /// Wall time of the run when it was trained.
    pub seconds: f64,
}

impl RunRecord {
    /// Reads a record; a missing or malformed file is an error naming it.
    pub fn read(path: &Path) -> Result<Self> {
        let text = fs::read_to_string(path).map_err(|e| DiscoError::io("read", path, e))?;
        serde_json::from_str(&text).map_err(|e| DiscoError::Malformed {
            path: path.to_path_buf(),
            why: format!("not a run record: {e}"),
        })
    }
}

/// Rows of a count matrix, for JSON.
pub fn count_rows(m: &Array2<u64>) -> Vec<Vec<u64>> {
    m.rows().into_iter().map(|r| r.to_vec()).collect()
}

/// A count matrix from JSON rows (all rows of one length).
pub fn count_matrix(rows: &[Vec<u64>], path: &Path) -> Result<Array2<u64>> {
    let cols = rows.first().map_or(0, Vec::len);
    if rows.iter().any(|r| r.len() != cols) {
        return Err(DiscoError::Malformed {
            path: path.to_path_buf(),
            why: "protocol count rows of different lengths".into(),
        });
    }
    Ok(Array2::from_shape_fn((rows.len(), cols), |(i, j)| rows[i][j]))
}

/// Rows of a 0/1 message matrix as strings (`"0110"`).
pub fn message_rows(m: &Array2<u8>) -> Vec<String> {
    m.rows()
        .into_iter()
        .map(|r| r.iter().map(|&b| if b > 0 { '1' } else { '0' }).collect())
        .collect()
}

/// A 0/1 message matrix from its row strings; anything but equal-length rows of
/// `0` and `1` is an error naming the file.
pub fn message_matrix(rows: &[String], path: &Path) -> Result<Array2<u8>> {
    let cols = rows.first().map_or(0, String::len);
    let bad = || DiscoError::Malformed {
        path: path.to_path_buf(),
        why: "message rows must be strings of 0 and 1 of one length".into(),
    };
    if rows
        .iter()
        .any(|r| r.len() != cols || r.chars().any(|c| c != '0' && c != '1'))
    {
        return Err(bad());
    }
    Ok(Array2::from_shape_fn((rows.len(), cols), |(i, j)| {
        u8::from(rows[i].as_bytes()[j] == b'1')
    }))
}

/// Where a run's record and table go.
pub fn record_path(runs_dir: &Path, stem: &str) -> PathBuf {
    runs_dir.join(format!("{stem}.json"))
}

/// What [`lookup`] found for one run.
#[derive(Debug)]
pub enum Lookup {
    /// No record: the run is to be trained.
    Missing,
    /// A record with the same key.
    Found(Box<RunRecord>),
    /// A record with a different key: the message says how it differs.
    Incompatible(String),
}

/// Looks a run up on disk. A record that cannot be read is an error naming the file.
pub fn lookup(path: &Path, key: &RunKey) -> Result<Lookup> {
    let bytes = match fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Lookup::Missing),
        Err(e) => return Err(DiscoError::io("read", path, e)),
    };
    let rec: RunRecord = serde_json::from_slice(&bytes).map_err(|e| DiscoError::Malformed {
        path: path.to_path_buf(),
        why: format!("not a run record ({e}); delete it to rerun that run"),
    })?;
    if rec.format != RECORD_FORMAT {
        return Ok(Lookup::Incompatible(format!(
            "record format {} (this build writes {RECORD_FORMAT})",
            rec.format
        )));
    }
    let on_disk = with_current_hyperparameters(&rec.key);
    if &on_disk == key {
        Ok(Lookup::Found(Box::new(rec)))
    } else {
        Ok(Lookup::Incompatible(key_difference(&on_disk, key)))
    }
}

/// A key as this build writes it: a record written before a hyperparameter
/// existed trained at that hyperparameter's default, so the key's `train`
/// gets the defaults of the fields it lacks (a key whose `train` is not a
/// config is left as it is, and differs).
pub fn with_current_hyperparameters(key: &RunKey) -> RunKey {
    let mut key = key.clone();
    if let Some(train) = key.get_mut("train") {
        if let Ok(cfg) = serde_json::from_value::<crate::learning::config::TrainConfig>(train.clone()) {
            *train = serde_json::to_value(cfg).expect("a config serialises");
        }
    }
    key
}

/// The fields in which two keys differ, as `field: on disk X, now Y`.
pub fn key_difference(on_disk: &RunKey, now: &RunKey) -> String {
    let mut out = Vec::new();
    diff_into("", on_disk, now, &mut out);
    if out.is_empty() {
        "(no difference)".into()
    } else {
        out.join("; ")
    }
}

fn diff_into(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => diff_into(&p, u, v, out),
                    (u, v) => out.push(format!(
                        "{p}: on disk {}, now {}",
                        u.map_or("absent".into(), |u| u.to_string()),
                        v.map_or("absent".into(), |v| v.to_string())
                    )),
                }
            }
        }
        _ if a != b => out.push(format!("{prefix}: on disk {a}, now {b}")),
        _ => {}
    }
}

/// Removes the temporary files (`*.tmp`) that a killed process left in `dir` (none is a result).
pub fn remove_stale_temporaries(dir: &Path) -> Result<usize> {
    let Ok(rd) = fs::read_dir(dir) else {
        return Ok(0);
    };
    let mut n = 0;
    for e in rd.flatten() {
        let p = e.path();
        let stale = p
            .extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| format!(".{x}") == crate::io::TEMP_SUFFIX);
        if stale && p.is_file() {
            fs::remove_file(&p).map_err(|err| DiscoError::io("remove", &p, err))?;
            n += 1;
        }
    }
    Ok(n)
}

/// Slice I of N (1-based) of a sweep: the jobs whose index is I - 1 mod N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// 1-based slice index.
    pub index: usize,
    /// Number of slices.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether job `i` (0-based, in the sweep's job order) is in this slice.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }

    /// Whether this is the whole sweep.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl FromStr for Shard {
    type Err = DiscoError;

    fn from_str(s: &str) -> Result<Self> {
        let bad = |why: &str| DiscoError::invalid("shard", s, why.to_string());
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 2/8 for the second of eight slices"))?;
        let index: usize = i.trim().parse().map_err(|_| bad("I is not a whole number"))?;
        let count: usize = n.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if index == 0 || index > count {
            return Err(bad("I must lie in 1..=N (slices are numbered from 1)"));
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::config::TrainConfig;

    #[test]
    fn shards_parse_and_partition_the_jobs() {
        let all: Vec<usize> = (0..23).collect();
        let mut union = Vec::new();
        for i in 1..=4 {
            let s: Shard = format!("{i}/4").parse().unwrap();
            let mine: Vec<usize> = all.iter().copied().filter(|&j| s.contains(j)).collect();
            assert!(mine.len() >= 5 && mine.len() <= 6, "{s}: {mine:?}");
            union.extend(mine);
        }
        union.sort();
        assert_eq!(union, all);
        for bad in ["0/4", "5/4", "1/0", "a/2", "3", "1/-2", ""] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("shard"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_key_from_before_a_hyperparameter_existed_still_matches() {
        let now = serde_json::json!({"unit": "ste", "train": TrainConfig::default()});
        let mut old = now.clone();
        old["train"].as_object_mut().unwrap().remove("entropy_coef");
        assert_ne!(old, now);
        assert_eq!(with_current_hyperparameters(&old), now);
        old["train"]["lr"] = 0.5.into();
        assert_ne!(with_current_hyperparameters(&old), now);
    }

    #[test]
    fn key_differences_name_the_field() {
        let a = serde_json::json!({"train": {"iterations": 100, "lr": 0.001}, "unit": "ste"});
        let b = serde_json::json!({"train": {"iterations": 200, "lr": 0.001}, "unit": "ste"});
        let d = key_difference(&a, &b);
        assert_eq!(d, "train.iterations: on disk 100, now 200");
        assert_eq!(key_difference(&a, &a), "(no difference)");
    }

    #[test]
    fn lookup_tells_missing_found_and_incompatible_apart() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let path = record_path(&dir, "ste-seed0");
        let key = serde_json::json!({"iterations": 10});
        assert!(matches!(lookup(&path, &key).unwrap(), Lookup::Missing));
        let rec = RunRecord {
            format: RECORD_FORMAT,
            key: key.clone(),
            points: vec![],
            sent_codes: vec![vec![1, 2], vec![3, 4]],
            received_codes: vec![vec![1, 2], vec![3, 4]],
            messages: vec![vec!["011".into(), "100".into()]],
            seconds: 1.0,
        };
        fs::write(&path, serde_json::to_vec(&rec).unwrap()).unwrap();
        assert!(matches!(lookup(&path, &key).unwrap(), Lookup::Found(_)));
        match lookup(&path, &serde_json::json!({"iterations": 20})).unwrap() {
            Lookup::Incompatible(why) => assert!(why.contains("iterations"), "{why}"),
            other => panic!("expected incompatible, got {other:?}"),
        }
        fs::write(&path, b"{\"format\": 1, \"key\"").unwrap();
        assert!(lookup(&path, &key).unwrap_err().to_string().contains("ste-seed0.json"));
        fs::write(dir.join("ste-seed0.csv.a1b2c3.tmp"), b"half").unwrap();
        assert_eq!(remove_stale_temporaries(&dir).unwrap(), 1);
        assert!(!dir.join("ste-seed0.csv.a1b2c3.tmp").exists());
        let m = count_matrix(&rec.sent_codes, &path).unwrap();
        assert_eq!(count_rows(&m), rec.sent_codes);
        let bits = message_matrix(&rec.messages[0], &path).unwrap();
        assert_eq!(bits.row(0).to_vec(), vec![0, 1, 1]);
        assert_eq!(message_rows(&bits), rec.messages[0]);
        assert!(message_matrix(&["01".into(), "2".into()], &path).is_err());
        // A record of an older format is incompatible, not silently reused.
        let mut old = rec.clone();
        old.format = RECORD_FORMAT - 1;
        fs::write(&path, serde_json::to_vec(&old).unwrap()).unwrap();
        match lookup(&path, &key).unwrap() {
            Lookup::Incompatible(why) => assert!(why.contains("format"), "{why}"),
            other => panic!("expected incompatible, got {other:?}"),
        }
    }
}
