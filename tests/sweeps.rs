//! Sweeps: parallel runs, tables, recordings.

use std::fs;
use std::io::BufReader;
use std::path::Path;

use dialbits::communication::units::UnitKind;
use dialbits::experiments::registry::Experiment;
use dialbits::experiments::sweep::{Figure, SweepArgs};
use dialbits::learning::config::TrainConfig;
use dialbits::sweeps::driver::run_sweep;
use rerun::external::re_log_encoding::Decoder;
use rerun::external::re_log_types::LogMsg;

fn figure(iterations: usize) -> Figure {
    let e = Experiment::SimpleMatrix;
    let train = TrainConfig {
        iterations,
        ..TrainConfig::default()
    };
    Figure::new(e.entry().binary, e.entry().name, ("test", "test"), e.task(), train, 200).unwrap()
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
        shard: dialbits::experiments::results::Shard::WHOLE,
        overwrite: false,
        resume_from: Vec::new(),
        viewer: Default::default(),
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
    let (t1, t2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (d1, d2) = (t1.path().to_path_buf(), t2.path().to_path_buf());
    let fig = figure(400);
    run_sweep(&fig, &sweep(&d1, 1, false)).unwrap();
    run_sweep(&fig, &sweep(&d2, 2, false)).unwrap();
    let a = fs::read(d1.join("data/fig6_simple_matrix.csv")).unwrap();
    let b = fs::read(d2.join("data/fig6_simple_matrix.csv")).unwrap();
    assert!(a.len() > 100);
    assert_eq!(a, b, "tables differ between 1 and 2 threads");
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
}

/// A sweep's recording decodes with rerun's decoder and holds data; no partial file stays.
#[test]
fn sweep_recording_decodes() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    run_sweep(&figure(200), &sweep(d, 2, true)).unwrap();
    let n = decode_rrd(&d.join("rec.rrd"));
    assert!(n > 10, "only {n} data messages");
    assert!(!d.join("rec.rrd.partial").exists());
}
