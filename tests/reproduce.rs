//! The `reproduce` command: resume after a kill, shards, bad input.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_reproduce");

mod common;

fn tmp(name: &str) -> common::Tmp {
    common::tmp(&format!("disco-repro-{name}"))
}

/// A small sweep: two experiments, one unit and one baseline, two seeds.
fn small(out: &Path, iterations: usize, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "--experiments=simple_matrix,error_correction",
        "--units=ste,no-comm",
        "--seeds=2",
        "--eval-every=50",
        "--eval-episodes=20",
        "--no-recording",
        "--no-responses",
        "--threads=2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.push(format!("--iterations={iterations}"));
    a.push(format!("--out-dir={}", out.display()));
    a.push(format!("--recordings-dir={}", out.join("recordings").display()));
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn run(args: &[String]) -> (bool, String, String) {
    let out = Command::new(BIN).args(args).output().expect("reproduce runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run_ok(args: &[String]) -> String {
    let (ok, stdout, stderr) = run(args);
    assert!(ok, "reproduce failed:\n{stdout}\n{stderr}");
    stdout
}

/// The table rows of a table4.md (the header names the folder, which differs).
fn table_rows(out: &Path) -> String {
    fs::read_to_string(out.join("table4.md"))
        .expect("table4.md written")
        .lines()
        .filter(|l| l.starts_with('|'))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every file under `dir`, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let Ok(rd) = fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            // (While a sweep runs, a temporary can be renamed between the
            // listing and the read: it is not a result yet.)
            let Ok(bytes) = fs::read(&p) else {
                continue;
            };
            out.push((p, bytes));
        }
    }
    out.sort();
    out
}

fn records(out: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    files(&out.join("data/runs"))
        .into_iter()
        .filter(|(p, _)| p.extension().is_some_and(|x| x == "json"))
        .collect()
}

#[test]
fn union_of_shards_equals_the_whole() {
    let (whole, shared, d1, d2) = (tmp("whole"), tmp("shared"), tmp("d1"), tmp("d2"));
    run_ok(&small(&whole, 300, &[]));
    let want = table_rows(&whole);
    assert!(want.contains("| simple_matrix | ste |") && want.contains("| error_correction | no-comm |"));
    // The per-seed outcomes and comparisons beside Table 4.
    let doc = fs::read_to_string(whole.join("table4.md")).unwrap();
    assert!(
        doc.contains("## Per-seed outcomes") && doc.contains("### error_correction"),
        "{doc}"
    );
    // Every run in marl-eval's layout: 6 evaluations (300 iterations, every 50),
    // the final-10% score (here the last evaluation alone) as the absolute metric.
    let export: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(whole.join("marl_eval.json")).unwrap()).unwrap();
    for experiment in ["simple_matrix", "error_correction"] {
        for unit in ["ste", "no-comm"] {
            for seed in 0..2 {
                let run = &export["disco"][experiment][unit][format!("run_{seed}")];
                let steps: Vec<&serde_json::Value> = (0..6).map(|k| &run[format!("step_{k}")]).collect();
                assert!(
                    steps.iter().all(|s| s["episode_return"].is_array()),
                    "{experiment} {unit} {seed}: {run}"
                );
                assert_eq!(steps[0]["step_count"], 50);
                assert_eq!(steps[5]["step_count"], 300);
                assert!(run["step_6"].is_null());
                assert_eq!(
                    run["absolute_metrics"]["episode_return"][0],
                    steps[5]["episode_return"][0]
                );
            }
        }
    }
    // Every figure of the selected experiments, as PNGs.
    for name in [
        "fig6_simple_matrix",
        "fig6_simple_matrix_comm",
        "fig6_simple_matrix_protocols",
        "fig10_error_correction",
        "fig10_error_correction_comm",
        "fig10_error_correction_protocols",
        "fig11_confusion_matrices",
    ] {
        let bytes = fs::read(whole.join("figures").join(format!("{name}.png"))).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{name}");
    }

    // Two slices into one folder: after the first, no Table 4; the slices are disjoint.
    let first = run_ok(&small(&shared, 300, &["--shard=1/2"]));
    assert!(first.contains("waits for the other slices"), "{first}");
    assert!(!shared.join("table4.md").exists());
    let after_first: Vec<PathBuf> = records(&shared).into_iter().map(|(p, _)| p).collect();
    assert_eq!(after_first.len(), 4, "{after_first:?}");
    run_ok(&small(&shared, 300, &["--shard=2/2"]));
    assert_eq!(records(&shared).len(), 8);
    // A final run without --shard finds everything and trains nothing.
    let last = run_ok(&small(&shared, 300, &[]));
    assert!(last.contains("4 of 4 runs found on disk"), "{last}");
    assert_eq!(table_rows(&shared), want);
    // The run records are the whole sweep's, but for the wall time.
    let content = |root: &Path| -> Vec<(PathBuf, serde_json::Value)> {
        records(root)
            .into_iter()
            .map(|(p, b)| {
                let mut v: serde_json::Value = serde_json::from_slice(&b).unwrap();
                v.as_object_mut().unwrap().remove("seconds");
                (p.strip_prefix(root).unwrap().to_path_buf(), v)
            })
            .collect()
    };
    let (a, b) = (content(&shared), content(&whole));
    assert_eq!(a.len(), b.len());
    for ((pa, va), (pb, vb)) in a.iter().zip(&b) {
        assert_eq!(pa, pb);
        assert!(
            va == vb,
            "{} differs between the sharded and the whole sweep",
            pa.display()
        );
    }

    // Slices in separate folders merge in table4.
    run_ok(&small(&d1, 300, &["--shard=1/2"]));
    run_ok(&small(&d2, 300, &["--shard=2/2"]));
    let md = d1.join("merged.md");
    let out = Command::new(env!("CARGO_BIN_EXE_table4"))
        .arg(format!("--data-dir={}", d1.join("data").display()))
        .arg(format!("--data-dir={}", d2.join("data").display()))
        .arg(format!("--output={}", md.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let merged: String = fs::read_to_string(&md)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with('|'))
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(merged, want);
    // The claims are judged on the merged runs, beside the table.
    let claims = fs::read_to_string(d1.join("claims.md")).unwrap();
    assert!(claims.contains("| 1 |") && claims.contains("| 2023 |"), "{claims}");
}

/// Copies the files under `from` for which `keep` holds to the same place under `to`.
fn copy_where(from: &Path, to: &Path, keep: impl Fn(&Path) -> bool) -> usize {
    let mut n = 0;
    for (p, bytes) in files(from).into_iter().filter(|(p, _)| keep(p)) {
        let dest = to.join(p.strip_prefix(from).unwrap());
        fs::create_dir_all(dest.parent().unwrap()).unwrap();
        fs::write(dest, bytes).unwrap();
        n += 1;
    }
    n
}

/// One path to every output (issue 29, item 2): a sweep trained live and the
/// same sweep made again from its run records and saved networks alone (the
/// per-run tables, whole tables, figures and documents all deleted) write
/// every output byte for byte the same: the tables, Table 4, the claims, the
/// findings, the marl-eval export, and every figure of both experiments
/// (curves, communication, mechanism, protocols) and Fig. 11's.
#[test]
fn every_output_is_the_same_from_a_live_sweep_and_from_its_records() {
    let (dir, live) = (tmp("one-path"), tmp("one-path-live"));
    let out = dir.join("out");
    let stdout = run_ok(&small(&out, 300, &[]));
    for binary in ["fig6_simple_matrix", "fig10_error_correction"] {
        assert!(stdout.contains(&format!("{binary}: 4 runs, 4 trained")), "{stdout}");
    }
    let kept = copy_where(&out, &live, |_| true);
    fs::remove_dir_all(&out).unwrap();
    // Only the commit markers (records) and the networks stay.
    let records = copy_where(&live, &out, |p| {
        let s = p.to_string_lossy();
        (s.contains("/data/runs/") && s.ends_with(".json")) || s.contains("/data/networks/")
    });
    assert_eq!(
        records,
        8 + 8 * 2,
        "8 records and 8 networks, each with its final evaluation"
    );
    let stdout = run_ok(&small(&out, 300, &[]));
    assert!(stdout.contains("0 trained"), "nothing is trained from disk:\n{stdout}");
    let (a, b) = (files(&live), files(&out));
    let names = |v: &[(PathBuf, Vec<u8>)], root: &Path| -> Vec<PathBuf> {
        v.iter()
            .map(|(p, _)| p.strip_prefix(root).unwrap().to_path_buf())
            .collect()
    };
    assert_eq!(names(&a, &live), names(&b, &out), "the same files");
    assert_eq!(a.len(), kept);
    for kind in [
        "_mechanism.png",
        "_comm.png",
        "_protocols.png",
        "fig11",
        "table4.md",
        "claims.md",
        "marl_eval.json",
    ] {
        assert!(
            a.iter().any(|(p, _)| p.to_string_lossy().contains(kind)),
            "the sweep writes a {kind}"
        );
    }
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs between the live sweep and its records", p.display());
    }
    // Table 4 and the marl-eval export read one cell at a time equal
    // those of one frame of every run.
    use dialbits::reports::{analysis, seeds};
    let data = vec![out.join("data")];
    let all = analysis::read_all(&data).unwrap();
    let whole = analysis::table4_rows(all.clone()).unwrap();
    let mut export = seeds::MarlEvalExport::default();
    let by_figure = analysis::table4_by_cell(&data, |df, rows| {
        export.merge(seeds::MarlEvalExport::of_runs(df, rows)?);
        Ok(())
    })
    .unwrap();
    assert_eq!(format!("{whole:?}"), format!("{by_figure:?}"));
    assert_eq!(export, seeds::MarlEvalExport::of_runs(&all, &whole).unwrap());
    assert_eq!(
        export.units_per_experiment(),
        [("error_correction", 2), ("simple_matrix", 2)],
        "both experiments, both units of each"
    );
}

#[test]
fn a_killed_sweep_resumes_to_the_same_table_redoing_only_what_is_missing() {
    let (whole, killed) = (tmp("uninterrupted"), tmp("killed"));
    // Long enough runs that the kill lands mid-sweep.
    let its = 20_000;
    run_ok(&small(&whole, its, &[]));

    let mut child = Command::new(BIN)
        .args(small(&killed, its, &[]))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while records(&killed).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(300), "no run finished");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = records(&killed);
    assert!(
        !before.is_empty() && before.len() < 8,
        "kill landed after {} runs",
        before.len()
    );
    // Every result file on disk is whole: records and tables parse.
    for (p, bytes) in files(&killed.join("data")) {
        let name = p.to_string_lossy().into_owned();
        if name.ends_with(".tmp") {
            continue; // a temporary, never read as a result; the next sweep removes it
        }
        if name.ends_with(".json") {
            serde_json::from_slice::<serde_json::Value>(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        } else if name.ends_with(".csv") {
            let text = String::from_utf8(bytes).unwrap();
            let widths: Vec<usize> = text.lines().map(|l| l.split(',').count()).collect();
            assert!(widths.len() > 1 && widths.iter().all(|&w| w == widths[0]), "{name}");
        }
    }

    let resumed = run_ok(&small(&killed, its, &[]));
    assert!(resumed.contains("found on disk (same config)"), "{resumed}");
    assert_eq!(table_rows(&killed), table_rows(&whole));
    // The runs that were on disk were not redone: same bytes, same modification time.
    for (p, bytes) in &before {
        assert_eq!(&fs::read(p).unwrap(), bytes, "{} changed", p.display());
    }
    assert_eq!(records(&killed).len(), 8);
    assert!(files(&killed.join("data"))
        .iter()
        .all(|(p, _)| !p.to_string_lossy().ends_with(".tmp")));
}

#[test]
fn bad_shards_unknown_experiments_and_incompatible_results_are_clear_errors() {
    let d = tmp("bad");
    for (flag, needle) in [
        ("--shard=3/2", "shard"),
        ("--shard=0/2", "shard"),
        ("--shard=x", "shard"),
        ("--experiments=bogus_matrix", "bogus_matrix"),
    ] {
        let (ok, _, stderr) = run(&small(&d, 300, &[flag]));
        assert!(!ok, "{flag} accepted");
        assert!(stderr.contains(needle), "{flag}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(!d.join("data").exists(), "a rejected command wrote results");
    // Every sweep is configured before anything is drawn: --quick caps the
    // seeds at 2, so 2 units x 2 seeds leave the fifth thread idle, and
    // the error comes before the response figures are written.
    let q = tmp("quick-threads");
    let out = q.join("analysis");
    let args: Vec<String> = [
        "--quick",
        "--units=ste,no-comm",
        "--seeds=5",
        "--threads=5",
        "--no-recording",
        "--out-dir",
        out.to_str().unwrap(),
        "--recordings-dir",
        q.join("rec").to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let (ok, _, stderr) = run(&args);
    assert!(!ok && stderr.contains("threads"), "{stderr}");
    assert!(
        !out.exists() && !q.join("rec").exists(),
        "a rejected command wrote figures"
    );

    run_ok(&small(&d, 300, &[]));
    let before = files(&d.join("data"));
    let table = fs::read(d.join("table4.md")).unwrap();
    let (ok, _, stderr) = run(&small(&d, 400, &[]));
    assert!(!ok);
    assert!(
        stderr.contains("incompatible") && stderr.contains("train.iterations: on disk 300, now 400"),
        "{stderr}"
    );
    assert_eq!(files(&d.join("data")), before, "results were touched");
    assert_eq!(fs::read(d.join("table4.md")).unwrap(), table);
    // --overwrite replaces them.
    run_ok(&small(&d, 400, &["--overwrite"]));
    assert!(fs::read_to_string(d.join("table4.md")).unwrap().contains("| 400 |"));
}
