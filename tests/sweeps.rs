//! Sweeps: parallel runs, tables, recordings.

use std::fs;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use disco::config::TrainConfig;
use disco::discretize::UnitKind;
use disco::experiment::{run_sweep, Figure, SweepArgs, Task};
use disco::presets::MatrixPreset;
use rerun::external::re_log_encoding::Decoder;
use rerun::external::re_log_types::LogMsg;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("disco-test-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn figure(iterations: usize) -> Figure {
    let p = MatrixPreset::simple_matrix();
    Figure {
        binary: p.binary,
        experiment: p.experiment,
        title: "test",
        paper_words: "test",
        task: Task::Matrix(p.setup),
        train: TrainConfig {
            iterations,
            ..TrainConfig::default()
        },
        ewma_alpha: 5e-5,
        protocol_episodes: 200,
    }
}

fn sweep(dir: &Path, threads: usize, record: bool) -> SweepArgs {
    SweepArgs {
        units: vec![UnitKind::Ste, UnitKind::StGs, UnitKind::Dru],
        seeds: 2,
        base_seed: 3,
        threads,
        recording: Some(dir.join("rec.rrd")),
        out_dir: dir.to_path_buf(),
        quick: false,
        no_recording: !record,
        shard: disco::results::Shard::WHOLE,
        overwrite: false,
    }
}

/// Decodes an .rrd with rerun's own decoder; returns the number of data messages.
pub fn decode_rrd(path: &Path) -> usize {
    let f = fs::File::open(path).expect("recording exists");
    assert!(f.metadata().unwrap().len() > 0, "recording is empty");
    let msgs = Decoder::<LogMsg>::decode_eager(BufReader::new(f)).expect("an rrd stream");
    let mut arrow = 0;
    for m in msgs {
        if let LogMsg::ArrowMsg(..) = m.expect("every message decodes") {
            arrow += 1;
        }
    }
    arrow
}

/// The table does not depend on the thread count.
#[test]
fn same_seed_same_table_with_one_and_two_threads() {
    let (d1, d2) = (tmp("t1"), tmp("t2"));
    let fig = figure(400);
    run_sweep(&fig, &sweep(&d1, 1, false)).unwrap();
    run_sweep(&fig, &sweep(&d2, 2, false)).unwrap();
    let t1 = fs::read(d1.join("data/fig6_simple_matrix.csv")).unwrap();
    let t2 = fs::read(d2.join("data/fig6_simple_matrix.csv")).unwrap();
    assert!(t1.len() > 100);
    assert_eq!(t1, t2, "tables differ between 1 and 2 threads");
    // One record and one table per (unit, seed), written as each run finished.
    let names: Vec<String> = fs::read_dir(d1.join("data/runs/fig6_simple_matrix"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.iter().filter(|n| n.ends_with(".csv")).count(), 6, "{names:?}");
    assert_eq!(names.iter().filter(|n| n.ends_with(".json")).count(), 6, "{names:?}");
    // The resolved config is saved next to the results.
    let cfg = fs::read_to_string(d1.join("data/fig6_simple_matrix.config.json")).unwrap();
    assert!(cfg.contains("\"iterations\": 400"), "{cfg}");
    let _ = fs::remove_dir_all(&d1);
    let _ = fs::remove_dir_all(&d2);
}

/// A sweep's recording decodes with rerun's decoder and holds data; no partial file stays.
#[test]
fn sweep_recording_decodes() {
    let d = tmp("rec");
    run_sweep(&figure(200), &sweep(&d, 2, true)).unwrap();
    let n = decode_rrd(&d.join("rec.rrd"));
    assert!(n > 10, "only {n} data messages");
    assert!(!d.join("rec.rrd.partial").exists());
    let _ = fs::remove_dir_all(&d);
}
