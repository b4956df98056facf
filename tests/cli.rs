//! The binaries as a user runs them: outputs, and clear errors on bad input.

use std::fs;
use std::io::BufReader;
use std::process::Command;

use rerun::external::re_log_encoding::Decoder;
use rerun::external::re_log_types::LogMsg;

mod common;

fn tmp(name: &str) -> common::Tmp {
    common::tmp(&format!("disco-cli-{name}"))
}

fn run(bin: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(bin).args(args).output().expect("binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const RESPONSE_BINS: [&str; 4] = [
    env!("CARGO_BIN_EXE_fig2_dru_response"),
    env!("CARGO_BIN_EXE_fig3_gs_response"),
    env!("CARGO_BIN_EXE_fig4_st_dru_response"),
    env!("CARGO_BIN_EXE_fig5_st_gs_response"),
];

#[test]
fn response_figures_write_a_decodable_recording_and_a_table() {
    for bin in RESPONSE_BINS.iter().chain([&env!("CARGO_BIN_EXE_response_histograms")]) {
        let d = tmp("resp");
        let rec = d.join("r.rrd");
        let (ok, stdout, stderr) = run(
            bin,
            &["--recording", rec.to_str().unwrap(), "--out-dir", d.to_str().unwrap()],
        );
        assert!(ok, "{bin}: {stderr}");
        // Eight histogram lines: {train, eval} x {+0.1, -0.1, +2.0, -2.0}.
        assert_eq!(
            stdout
                .lines()
                .filter(|l| l.starts_with("train") || l.starts_with("eval"))
                .count(),
            8,
            "{stdout}"
        );
        let f = fs::File::open(&rec).unwrap();
        assert!(f.metadata().unwrap().len() > 0);
        let msgs: Vec<LogMsg> = Decoder::<LogMsg>::decode_eager(BufReader::new(f))
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        let arrow = msgs.iter().filter(|m| matches!(m, LogMsg::ArrowMsg(..))).count();
        assert!(
            arrow >= 9,
            "{bin}: {arrow} data messages (8 histograms + notebook expected)"
        );
        assert!(fs::read_dir(&d)
            .unwrap()
            .any(|e| e.unwrap().path().extension().is_some_and(|x| x == "md")));
        // The figure as a PNG, where the binary says it wrote it.
        let png = stdout
            .lines()
            .find_map(|l| l.strip_prefix("figure: "))
            .unwrap_or_else(|| panic!("{bin}: no figure line in {stdout}"));
        let bytes = fs::read(png).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{png}");
    }
}

#[test]
fn bad_unit_parameters_are_clear_errors() {
    let bin = RESPONSE_BINS[0];
    let d = tmp("bad");
    let rec = d.join("r.rrd");
    for (flag, value, word) in [
        ("--sigma", "0", "sigma"),
        ("--sigma", "-1", "sigma"),
        ("--tau", "0", "tau"),
        ("--sigma", "NaN", "sigma"),
        ("--tau", "inf", "tau"),
    ] {
        let arg = format!("{flag}={value}");
        let (ok, _, stderr) = run(bin, &[&arg, "--recording", rec.to_str().unwrap()]);
        assert!(!ok, "{flag} {value} accepted");
        assert!(stderr.contains(word), "{flag} {value}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let (ok, _, stderr) = run(env!("CARGO_BIN_EXE_response_histograms"), &["--unit", "bogus"]);
    assert!(!ok && stderr.contains("bogus"), "{stderr}");
}

#[test]
fn an_unwritable_recording_path_is_a_clear_error() {
    let (ok, _, stderr) = run(RESPONSE_BINS[1], &["--recording", "/proc/disco/nope.rrd"]);
    assert!(!ok);
    assert!(stderr.contains("/proc/disco"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Runs a sweep binary with each bad argument list: each must fail with a message
/// naming its word, without a panic, and leave no result table in a fresh folder.
fn assert_sweep_rejects(bin: &str, name: &str, cases: &[(&[&str], &str)]) {
    let d = tmp(name);
    let out = d.to_str().unwrap();
    for (args, word) in cases {
        let mut a = args.to_vec();
        a.extend(["--out-dir", out, "--no-recording"]);
        let (ok, _, stderr) = run(bin, &a);
        assert!(!ok, "{args:?} accepted");
        assert!(stderr.contains(word), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    // Nothing was written by the failed runs.
    assert!(!d.join("data").exists(), "a failed run wrote results");
}

#[test]
fn matrix_figure_rejects_bad_budgets_and_bit_counts() {
    assert_sweep_rejects(
        env!("CARGO_BIN_EXE_fig7_complex_matrix"),
        "fig7bad",
        &[
            (&["--iterations", "0"], "iterations"),
            (&["--bits", "7"], "bits"),
            (&["--seeds", "0"], "seeds"),
            (&["--lr=-1"], "lr"),
            (&["--threads", "100000"], "threads"),
            // 1 unit x 2 seeds: a third thread would never get a run.
            (&["--units", "ste", "--seeds", "2", "--threads", "3"], "threads"),
            // Flags that only other units read, given to RIAL alone.
            (&["--units", "rial", "--sigma", "1"], "sigma"),
            (&["--units", "rial", "--tau-schedule", "linear"], "tau-schedule"),
            (&["--units", "rial,ste", "--entropy-coef", "0.1"], "entropy-coef"),
            (&["--units", "reinforce", "--entropy-coef=-0.1"], "entropy-coef"),
            // RIAL's message Q-values for 2^9 messages: refused before any unit trains.
            (&["--bits", "9", "--units", "ste,rial"], "up to 8 bits"),
            // A schedule whose end is above its start.
            (
                &["--units", "gs", "--tau-schedule", "linear", "--tau-end", "2"],
                "tau-end",
            ),
        ],
    );
}

#[test]
fn table4_rejects_a_malformed_table_and_keeps_the_old_summary() {
    let d = tmp("t4");
    let data = d.join("data");
    fs::create_dir_all(data.join("runs/fig6_simple_matrix")).unwrap();
    fs::write(
        data.join("runs/fig6_simple_matrix/x.csv"),
        "experiment,unit,seed\nsimple_matrix,ste,notanumber\n",
    )
    .unwrap();
    let out = d.join("table4.md");
    fs::write(&out, "old").unwrap();
    let (ok, _, stderr) = run(
        env!("CARGO_BIN_EXE_table4"),
        &["--data-dir", data.to_str().unwrap(), "--output", out.to_str().unwrap()],
    );
    assert!(!ok);
    assert!(stderr.contains("x.csv"), "{stderr}");
    assert_eq!(fs::read_to_string(&out).unwrap(), "old");
}

#[test]
fn speaker_listener_rejects_bad_message_sizes_replay_and_integration() {
    assert_sweep_rejects(
        env!("CARGO_BIN_EXE_fig9_speaker_listener"),
        "fig9bad",
        &[
            (&["--bits=0"], "bits"),
            (&["--replay=8"], "replay"),
            (&["--replay=500", "--learning-starts=501"], "learning-starts"),
            (&["--integration=v5"], "v5"),
        ],
    );
}

/// A search on the Simple Matrix: two configs (the defaults and the rllib
/// regime) x two units x one seed at a tiny budget; its summary ranks the
/// configs, gives Kendall's W and judges claim 1 for each config; a rerun
/// trains nothing and writes the same summary.
#[test]
fn search_runs_every_config_and_summarises_and_resumes() {
    let bin = env!("CARGO_BIN_EXE_search");
    let d = tmp("search");
    let space = d.join("space.json");
    fs::write(
        &space,
        r#"[{}, {"regime": ["rllib"], "dueling": [0], "learning-starts": [64]}]"#,
    )
    .unwrap();
    let out = d.join("out");
    let args = [
        "--experiment",
        "simple_matrix",
        "--space",
        space.to_str().unwrap(),
        "--iterations",
        "300",
        "--eval-every",
        "50",
        "--seeds",
        "1",
        "--units",
        "dru,ste,no-comm",
        "--out-dir",
        out.to_str().unwrap(),
    ];
    let (ok, stdout, stderr) = run(bin, &args);
    assert!(ok, "{stderr}");
    let md = fs::read_to_string(out.join("search/simple_matrix.md")).unwrap();
    assert!(
        md.contains("| 2 | `c") && md.contains("regime=rllib dueling=0 learning-starts=64"),
        "{md}"
    );
    assert!(md.contains("Kendall's W") || md.contains("two units"), "{md}");
    assert!(md.contains("claim 1"), "{md}");
    assert!(out.join("search/simple_matrix.png").exists());
    assert_eq!(stdout.matches("to train").count(), 0, "{stdout}");
    let (ok, stdout2, stderr) = run(bin, &args);
    assert!(ok, "{stderr}");
    assert_eq!(stdout2.matches("0 to train").count(), 2, "{stdout2}");
    assert_eq!(fs::read_to_string(out.join("search/simple_matrix.md")).unwrap(), md);
}

/// Bad search spaces are errors naming the file, the parameter and the
/// value, before anything trains or is written.
#[test]
fn bad_search_spaces_are_clear_errors_that_write_nothing() {
    let bin = env!("CARGO_BIN_EXE_search");
    let d = tmp("search-bad");
    for (text, want) in [
        (r#"{"learning-rate": [0.001]}"#, "learning-rate"),
        (r#"{"lr": ["fast"]}"#, "\"fast\""),
        (r#"{"sigma": []}"#, "empty"),
        (r#"{"lr": [0.001], "eps-end": [1.5]}"#, "1.5"),
    ] {
        let space = d.join("space.json");
        fs::write(&space, text).unwrap();
        let out = d.join("out");
        let (ok, _, stderr) = run(
            bin,
            &[
                "--experiment",
                "simple_matrix",
                "--space",
                space.to_str().unwrap(),
                "--out-dir",
                out.to_str().unwrap(),
            ],
        );
        assert!(!ok, "{text}");
        assert!(
            stderr.contains("space.json") && stderr.contains(want),
            "{text}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists(), "{text}: nothing is written");
    }
}

/// `--regime rllib` through a figure binary: the resolved config in the run
/// record carries RLlib's defaults, and a flag given beside it wins.
#[test]
fn regime_flag_reaches_the_run_records() {
    let d = tmp("regime");
    let (ok, _, stderr) = run(
        env!("CARGO_BIN_EXE_fig6_simple_matrix"),
        &[
            "--regime",
            "rllib",
            "--lr",
            "1e-3",
            "--iterations",
            "300",
            "--learning-starts",
            "64",
            "--seeds",
            "1",
            "--units",
            "st-dru",
            "--no-recording",
            "--out-dir",
            d.to_str().unwrap(),
        ],
    );
    assert!(ok, "{stderr}");
    let rec: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("data/runs/fig6_simple_matrix/st-dru-seed0.json")).unwrap())
            .unwrap();
    let train = &rec["key"]["train"];
    assert_eq!(train["regime"], "rllib", "{train}");
    assert_eq!(train["dueling"], 256);
    assert_eq!(train["loss"], "huber");
    assert_eq!(train["lr"].as_f64().unwrap() as f32, 1e-3);
}

#[test]
fn switch_riddle_rejects_too_few_prisoners_wider_messages_and_the_rllib_regime() {
    assert_sweep_rejects(
        env!("CARGO_BIN_EXE_switch_riddle"),
        "switchbad",
        &[
            (&["--agents", "2"], "at least 3"),
            (&["--agents", "5"], "n = 3 or n = 4"),
            (&["--bits", "2"], "one bit"),
            (&["--regime", "rllib"], "regime"),
            (&["--dueling", "8"], "dueling"),
        ],
    );
}

/// A tiny Switch Riddle sweep end to end: its table, its decision tables
/// beside the paper's protocol, and its row in Table 4, all through the
/// code every figure uses; a rerun trains nothing.
#[test]
fn switch_riddle_writes_its_table_protocols_and_table4_row() {
    let d = tmp("switch");
    let out = d.to_str().unwrap();
    let args = [
        "--units",
        "dru,no-comm",
        "--seeds",
        "1",
        "--iterations",
        "30",
        "--a-hidden",
        "16",
        "--out-dir",
        out,
        "--no-recording",
    ];
    let (ok, stdout, stderr) = run(env!("CARGO_BIN_EXE_switch_riddle"), &args);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("2 runs (2 trained"), "{stdout}");
    let md = fs::read_to_string(d.join("switch_riddle_protocols.md")).unwrap();
    assert!(md.contains("| DRU | 0 |") && md.contains("| No comm. | 0 |"), "{md}");
    assert!(
        md.contains("## DRU (seed 0)") && md.contains("| 1 | first | none |"),
        "{md}"
    );
    assert!(d.join("figures/switch_riddle.png").exists());
    let (ok, stdout, _) = run(env!("CARGO_BIN_EXE_switch_riddle"), &args);
    assert!(ok && stdout.contains("2 runs (0 trained"), "{stdout}");
    let table = d.join("table4.md");
    let (ok, stdout, stderr) = run(
        env!("CARGO_BIN_EXE_table4"),
        &[
            "--data-dir",
            d.join("data").to_str().unwrap(),
            "--output",
            table.to_str().unwrap(),
        ],
    );
    assert!(ok, "{stderr}");
    assert!(stdout.contains("switch_riddle"), "{stdout}");
}
