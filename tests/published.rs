//! The published run sets (`analysis/runs/`): a set rebuilds Table 4, the
//! claims and the findings byte for byte without any run record, and a
//! sweep resumes from a set imported on another machine.

use std::fs;
use std::path::Path;
use std::process::Command;

mod common;

const REPRODUCE: &str = env!("CARGO_BIN_EXE_reproduce");
const TABLE4: &str = env!("CARGO_BIN_EXE_table4");

fn run(bin: &str, args: &[String]) -> String {
    let out = Command::new(bin).args(args).output().expect("the binary runs");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{bin} {args:?} failed:\n{stdout}\n{stderr}");
    stdout
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// The arguments of a small sweep of two experiments (every unit the claims
/// about them name, and the no-comm baseline), two seeds, into `out`.
fn small_args(out: &Path) -> Vec<String> {
    let mut a = s(&[
        "--experiments=simple_matrix,error_correction",
        "--units=dru,ste,gs,st-dru,st-gs,no-comm",
        "--seeds=2",
        "--iterations=600",
        "--eval-every=50",
        "--eval-episodes=20",
        "--no-recording",
        "--no-responses",
        "--threads=2",
    ]);
    a.push(format!("--out-dir={}", out.display()));
    a.push(format!("--recordings-dir={}", out.join("rec").display()));
    a
}

fn a_table(dir: &Path) -> std::path::PathBuf {
    dir.join("a").join("table4.md")
}

const OUTPUTS: [&str; 3] = ["table4.md", "claims.md", "findings.md"];

/// Published and read back, a results folder gives the same Table 4,
/// claims and findings (bytes) as its run tables; the set's files are
/// deterministic; a sweep into a fresh folder with the set imported trains
/// nothing.
#[test]
fn a_published_set_rebuilds_every_table_and_resumes_a_sweep() {
    let dir = common::tmp("disco-published");
    let out = dir.join("run");
    run(REPRODUCE, &small_args(&out));
    let set = dir.join("pub").join("small");
    let (a, b) = (dir.join("a"), dir.join("b"));
    run(
        TABLE4,
        &[
            format!("--data-dir={}", out.join("data").display()),
            format!("--output={}", a.join("table4.md").display()),
            format!("--publish={}", set.display()),
            "--setting=small".into(),
        ],
    );
    let points = fs::read(dir.join("pub/small.points.csv.xz")).unwrap();
    // Without any run record: only the set.
    run(
        TABLE4,
        &[
            format!("--from={}", set.display()),
            format!("--output={}", b.join("table4.md").display()),
        ],
    );
    for f in OUTPUTS {
        let (x, y) = (
            fs::read_to_string(a.join(f)).unwrap(),
            fs::read_to_string(b.join(f)).unwrap(),
        );
        assert_eq!(x, y, "{f} differs when rebuilt from the published set");
    }
    assert!(fs::read_to_string(b.join("claims.md")).unwrap().contains("| 6 |"));
    // The first seed only: the Table 4 of a one-seed sweep.
    run(
        TABLE4,
        &[
            format!("--from={}", set.display()),
            "--seeds=1".into(),
            format!("--output={}", dir.join("c/table4.md").display()),
        ],
    );
    let one = fs::read_to_string(dir.join("c/table4.md")).unwrap();
    assert!(one.contains("from 12 runs"), "{one}");
    assert_eq!(
        dialbits::reports::published::read(std::slice::from_ref(&set), Some(1))
            .unwrap()
            .runs
            .len(),
        12
    );
    // Publishing again gives the same bytes.
    run(
        TABLE4,
        &[
            format!("--data-dir={}", out.join("data").display()),
            format!("--output={}", dir.join("d/table4.md").display()),
            format!("--publish={}", set.display()),
            "--setting=small".into(),
        ],
    );
    assert_eq!(fs::read(dir.join("pub/small.points.csv.xz")).unwrap(), points);

    // Another machine: import the set into an empty folder, and the same sweep trains nothing.
    let fresh = dir.join("fresh");
    let published = dialbits::reports::published::read(std::slice::from_ref(&set), None).unwrap();
    assert_eq!(published.runs.len(), 2 * 6 * 2);
    assert_eq!(dialbits::reports::published::import(&published, &fresh).unwrap(), 24);
    assert_eq!(
        dialbits::reports::published::import(&published, &fresh).unwrap(),
        0,
        "nothing twice"
    );
    let a = small_args(&fresh);
    let stdout = run(REPRODUCE, &a);
    assert!(stdout.contains("12 runs, 0 trained"), "{stdout}");
    // The same from the command line: `--resume-from` imports the set first.
    let other = dir.join("other");
    let mut b = small_args(&other);
    b.push(format!("--resume-from={}", set.display()));
    let stdout = run(REPRODUCE, &b);
    assert!(stdout.contains("published runs imported"), "{stdout}");
    assert!(stdout.contains("12 runs, 0 trained"), "{stdout}");
    assert_eq!(
        fs::read_to_string(other.join("table4.md")).unwrap(),
        fs::read_to_string(a_table(&dir)).unwrap(),
        "Table 4 of the resumed sweep is the original's"
    );
    // Every figure drawn from the fresh runs (full precision) is the one
    // drawn from their published set (six significant digits), byte for
    // byte: figures are drawn at the published precision.
    let pngs = |d: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = fs::read_dir(d.join("figures"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .map(|p| {
                (
                    p.file_name().unwrap().to_string_lossy().into_owned(),
                    fs::read(&p).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let (fresh_pngs, published_pngs) = (pngs(&out), pngs(&other));
    let names: Vec<&str> = fresh_pngs.iter().map(|p| p.0.as_str()).collect();
    for want in [
        "fig6_simple_matrix.png",
        "fig6_simple_matrix_comm.png",
        "fig10_error_correction_mechanism.png",
    ] {
        assert!(names.contains(&want), "{want} not drawn: {names:?}");
    }
    assert_eq!(names, published_pngs.iter().map(|p| p.0.as_str()).collect::<Vec<_>>());
    for ((name, x), (_, y)) in fresh_pngs.iter().zip(&published_pngs) {
        assert!(x == y, "{name} differs between the fresh runs and their published set");
    }
    // What the pictures are drawn from: the curves at the published precision
    // are the same numbers from both, where the raw ones are not (the fresh
    // runs' further digits, which can move a pixel on a longer run).
    use dialbits::reports::analysis::Curves;
    use dialbits::reports::published::at_published_precision;
    let cells = |d: &Path| -> Vec<Vec<std::path::PathBuf>> {
        dialbits::recording::tables::run_tables_by_cell(&[d.join("data")])
            .unwrap()
            .into_iter()
            .filter(|c| c[0].to_string_lossy().contains("fig10_error_correction"))
            .collect()
    };
    let columns = [
        "comm_amplitude_ewma",
        "message_entropy",
        "causal_influence",
        "grad_cosine",
        "train_loss",
    ];
    let curves_of = |d: &Path, rounded: bool| -> Vec<dialbits::reports::analysis::Curve> {
        let c = if rounded {
            Curves::of_cells(&cells(d), at_published_precision)
        } else {
            Curves::of_cells(&cells(d), Ok)
        }
        .unwrap();
        ["dru", "ste", "gs", "st-dru", "st-gs"]
            .iter()
            .flat_map(|u| columns.iter().map(|col| c.get(u, col)).collect::<Vec<_>>())
            .collect()
    };
    let (fresh, imported) = (curves_of(&out, true), curves_of(&other, true));
    assert!(fresh.iter().all(|c| !c.is_empty()));
    assert_eq!(
        fresh, imported,
        "the curves drawn differ between fresh and published runs"
    );
    assert_ne!(
        curves_of(&out, false),
        curves_of(&other, false),
        "the raw curves should differ in their last digits"
    );
}

/// A set that is not xz, or lacks its runs file, is an error naming the file.
#[test]
fn a_broken_set_is_an_error_naming_its_file() {
    let dir = common::tmp("disco-published-bad");
    let prefix = dir.join("bad");
    fs::write(dialbits::reports::published::points_path(&prefix), b"not xz").unwrap();
    let err = dialbits::reports::published::read(std::slice::from_ref(&prefix), None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.points.csv.xz") && err.contains("not an xz file"),
        "{err}"
    );
    let out = Command::new(TABLE4)
        .args([format!("--from={}", dir.join("missing").display())])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("missing.points.csv.xz"), "{stderr}");
}

/// The rows of a set's points file (`<prefix>.points.csv.xz`) of one
/// experiment below `seeds`, without the `setting` column (the first).
fn points_rows(prefix: &Path, experiment: &str, seeds: usize) -> Vec<String> {
    let bytes = dialbits::reports::published::unxz(&dialbits::reports::published::points_path(prefix))
        .expect("the set's points file");
    let text = String::from_utf8(bytes).expect("CSV text");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).expect("the column");
    let (e, seed) = (col("experiment"), col("seed"));
    lines
        .filter(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[e] == experiment && f[seed].parse::<usize>().expect("a seed index") < seeds
        })
        .map(|l| l.split_once(',').expect("a setting column").1.to_string())
        .collect()
}

/// The published sets are what today's code trains, checked on a sample:
/// every method on the speaker-listener (the cheapest experiment at the
/// paper's budget), seeds 0-2, retrained here and published again, gives
/// the committed sets' points line for line (the 6-significant-digit
/// columns as published). A change of the code's numerics that leaves the
/// published runs behind (as the tie rule of RIAL's greedy message did, seen
/// first at seed 2 from iteration 7,450) fails here.
#[test]
fn the_published_sets_are_what_todays_code_trains() {
    let dir = common::tmp("disco-published-retrain");
    let out = dir.join("run");
    let mut args = s(&[
        "--experiments=speaker_listener",
        "--units=dru,ste,gs,st-dru,st-gs,no-comm,continuous,reinforce,rial",
        "--seeds=3",
        "--no-recording",
        "--no-responses",
        "--threads=2",
    ]);
    args.push(format!("--out-dir={}", out.display()));
    run(REPRODUCE, &args);
    let prefix = dir.join("retrained");
    run(
        TABLE4,
        &[
            format!("--data-dir={}", out.join("data").display()),
            format!("--publish={}", prefix.display()),
            "--setting=defaults".to_string(),
            format!("--output={}", dir.join("t").join("table4.md").display()),
        ],
    );
    let mut retrained = points_rows(&prefix, "speaker_listener", 3);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis").join("runs");
    let mut published = points_rows(&root.join("defaults"), "speaker_listener", 3);
    published.extend(points_rows(&root.join("beyond"), "speaker_listener", 3));
    // 9 methods x 3 seeds x 400 evaluation points (every 50 of 20,000 iterations).
    assert_eq!(
        published.len(),
        9 * 3 * 400,
        "the committed sets' speaker-listener points"
    );
    assert_eq!(retrained.len(), published.len(), "the same points retrained");
    retrained.sort();
    published.sort();
    let differ: Vec<_> = retrained.iter().zip(&published).filter(|(a, b)| a != b).collect();
    assert!(
        differ.is_empty(),
        "{} of {} points differ from the published sets, e.g. retrained {}\npublished {}",
        differ.len(),
        retrained.len(),
        differ[0].0,
        differ[0].1
    );
    // The runs files too: each run's score, amplitudes and final protocol,
    // bit for bit. Not its wall time, nor its key's text: a run trained
    // before a config field was added has a key without it, and a sweep
    // resuming from the set still finds it (the field's default is the
    // value it was trained with).
    let runs_of = |prefixes: &[std::path::PathBuf]| {
        let set = dialbits::reports::published::read(prefixes, Some(3)).expect("a set");
        let mut rows: Vec<_> = set
            .runs
            .iter()
            .filter(|r| r.id.0 == "speaker_listener")
            .map(|r| {
                (
                    r.id.clone(),
                    [r.final_return, r.final_amplitude_ewma, r.peak_amplitude_ewma].map(f64::to_bits),
                    (r.sent_codes.clone(), r.received_codes.clone()),
                )
            })
            .collect();
        rows.sort();
        rows
    };
    let published_runs = runs_of(&[root.join("defaults"), root.join("beyond")]);
    assert_eq!(published_runs.len(), 9 * 3, "the committed sets' speaker-listener runs");
    assert!(runs_of(&[prefix]) == published_runs, "the runs files differ");
}

/// The committed run data stays under 80 MB in all (issue 43's budget): the
/// sets are xz-compressed, and the arms' Complex Matrix sets thinned
/// (`dialbits::experiments::arms::thin`). A set that would break it has to
/// be thinned or re-encoded before it is committed.
#[test]
fn the_committed_run_data_stays_under_80_mb() {
    let runs = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis/runs");
    let mut total = 0u64;
    for entry in fs::read_dir(&runs).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.ends_with(".points.csv.xz") || name.ends_with(".runs.csv.xz") || name == "README.md",
            "{name}: analysis/runs holds only published sets"
        );
        total += fs::metadata(&path).unwrap().len();
    }
    assert!(total < 80_000_000, "analysis/runs is {total} bytes");
}
