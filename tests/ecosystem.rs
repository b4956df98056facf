//! How the suite fits its users' tools: Rerun's own recording options
//! (`--save`, `--connect`, `--spawn`, `--serve`) and the recording's name and
//! properties read back with Rerun's decoder; a Matrix game from flags; the
//! `evaluate` binary on saved runs of each task.

use std::fs;
use std::io::{BufReader, Read as _};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rerun::external::re_log_encoding::Decoder;
use rerun::external::re_log_types::LogMsg;
use rerun::log::Chunk;

mod common;

fn run_in(dir: &Path, bin: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(bin)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every chunk of an .rrd (recording and blueprint stores), decoded by Rerun.
fn chunks(path: &Path) -> Vec<Chunk> {
    let f = fs::File::open(path).expect("recording exists");
    let msgs = Decoder::<LogMsg>::decode_eager(BufReader::new(f)).expect("an rrd stream");
    msgs.into_iter()
        .filter_map(|m| match m.expect("every message decodes") {
            LogMsg::ArrowMsg(_, msg) => Some(Chunk::from_arrow_msg(&msg).expect("a chunk")),
            _ => None,
        })
        .collect()
}

/// The text of every chunk at entity paths starting with `prefix`.
fn text_at(chunks: &[Chunk], prefix: &str) -> String {
    chunks
        .iter()
        .filter(|c| c.entity_path().to_string().starts_with(prefix))
        .map(|c| format!("{c}"))
        .collect::<Vec<_>>()
        .join("\n")
}

const FIG2: &str = env!("CARGO_BIN_EXE_fig2_dru_response");

/// `--save PATH` writes the file there; the recording carries its name and
/// the `disco` properties, which Rerun's decoder reads back.
#[test]
fn saved_recording_has_a_name_and_properties() {
    let d = common::tmp("disco-eco-save");
    let path = d.join("r.rrd");
    let (ok, _, stderr) = run_in(
        &d,
        FIG2,
        &["--draws", "200", "--out-dir", ".", "--save", path.to_str().unwrap()],
    );
    assert!(ok, "{stderr}");
    assert!(!d.join("recordings").exists(), "--save wrote the default file too");
    let all = chunks(&path);
    let props = text_at(&all, "/__properties");
    assert!(props.contains("fig2_dru_response"), "no recording name in {props}");
    for field in ["binary", "unit", "draws", "seed"] {
        assert!(props.contains(field), "property {field} missing: {props}");
    }
    assert!(props.contains("200"), "draws value missing: {props}");
}

/// Rerun's options are parsed and checked: `--recording` and `--save`
/// naming different files, a live option beside a file, `--stdout` (our
/// tables go to stdout) are clear errors; `--spawn` looks for a viewer.
#[test]
fn viewer_options_conflict_clearly_and_spawn_looks_for_a_viewer() {
    let d = common::tmp("disco-eco-conflicts");
    for (args, word) in [
        (&["--recording", "a.rrd", "--save", "b.rrd"][..], "--recording"),
        (&["--connect", "--recording", "a.rrd"][..], "choose one"),
        (&["--stdout"][..], "--stdout"),
    ] {
        let mut a = args.to_vec();
        a.extend(["--draws", "100", "--out-dir", "."]);
        let (ok, _, stderr) = run_in(&d, FIG2, &a);
        assert!(!ok, "{args:?} accepted");
        assert!(stderr.contains(word), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    // --spawn runs `rerun` from PATH: with none there, it says so.
    let empty = common::tmp("disco-eco-path");
    let out = Command::new(FIG2)
        .current_dir(&d)
        .env("PATH", &*empty)
        .args(["--spawn", "--draws", "100", "--out-dir", "."])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "spawned without a viewer");
    assert!(stderr.to_lowercase().contains("rerun"), "{stderr}");
    assert!(!d.join("recordings").exists(), "--spawn wrote a file");
}

/// `--connect URL` sends the recording to that address (a gRPC client's
/// HTTP/2 preface arrives at a socket listening there) and writes no file.
#[test]
fn connect_sends_the_recording_to_the_given_viewer_address() {
    let d = common::tmp("disco-eco-connect");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("rerun+http://127.0.0.1:{}/proxy", listener.local_addr().unwrap().port());
    let child = Child(
        Command::new(FIG2)
            .current_dir(&d)
            .args(["--connect", &url, "--draws", "200", "--out-dir", "."])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    listener.set_nonblocking(true).unwrap();
    let start = Instant::now();
    let mut stream = loop {
        match listener.accept() {
            Ok((s, _)) => break s,
            Err(_) if start.elapsed() < Duration::from_secs(60) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("no connection within 60 s: {e}"),
        }
    };
    stream.set_nonblocking(false).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut preface = [0u8; 24];
    stream.read_exact(&mut preface).unwrap();
    drop(child);
    assert_eq!(
        &preface, b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n",
        "not an HTTP/2 (gRPC) client"
    );
    assert!(!d.join("recordings").exists(), "--connect wrote a file");
}

/// A child process killed when the test ends, passed or failed.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `--serve` serves Rerun's web viewer (its address in Rerun's log on
/// stderr) and the gRPC server it connects to (port 9876), and keeps both up
/// after the work is done.
#[test]
fn serve_starts_the_web_viewer() {
    use std::io::BufRead as _;
    let d = common::tmp("disco-eco-serve");
    let mut child = Child(
        Command::new(FIG2)
            .current_dir(&d)
            .args(["--serve", "--draws", "200", "--out-dir", "."])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let stderr = BufReader::new(child.0.stderr.take().unwrap());
    let mut url = None;
    let mut log = Vec::new();
    for line in stderr.lines() {
        let line = line.unwrap();
        if let Some(i) = line.find("connect at http://127.0.0.1:") {
            let rest = &line[i + "connect at http://".len()..];
            url = Some(rest.split('?').next().unwrap().to_string());
        }
        log.push(line);
        if url.is_some() && log.iter().any(|l| l.contains("Sleeping indefinitely")) {
            break;
        }
    }
    let host = url.unwrap_or_else(|| panic!("no web viewer address in {log:?}"));
    let get = |host: &str| {
        use std::io::Write as _;
        let mut s = std::net::TcpStream::connect(host).expect("the web viewer listens");
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            .unwrap();
        let mut body = String::new();
        let _ = s.read_to_string(&mut body);
        body
    };
    let page = get(&host);
    assert!(page.starts_with("HTTP/1.1 200"), "{}", &page[..page.len().min(200)]);
    assert!(
        page.to_lowercase().contains("rerun"),
        "{}",
        &page[..page.len().min(300)]
    );
    assert!(
        std::net::TcpStream::connect("127.0.0.1:9876").is_ok(),
        "no gRPC server on 9876"
    );
    // The work finished (the table is written) and the binary is still serving.
    assert!(d.join("fig2_dru_response.md").exists());
    assert!(
        child.0.try_wait().unwrap().is_none(),
        "the binary exited instead of serving"
    );
}

const FIG6: &str = env!("CARGO_BIN_EXE_fig6_simple_matrix");

/// A Matrix game from flags: the config and the printed outcome say which
/// game it was; bad combinations are errors before anything is written.
#[test]
fn a_matrix_game_from_flags_is_checked_and_named() {
    let d = common::tmp("disco-eco-game");
    let out = d.to_str().unwrap();
    let base = [
        "--iterations",
        "200",
        "--seeds",
        "1",
        "--units",
        "ste",
        "--no-recording",
        "--out-dir",
        out,
    ];
    for (args, word) in [
        (&["--numbers", "8", "--bits", "2"][..], "fewer than the 8 numbers"),
        (&["--flip-bits", "2"][..], "--flip-prob too"),
        (&["--flip-prob", "1.5"][..], "flip-prob"),
        (&["--flip-prob", "0.5", "--flip-bits", "3"][..], "flip-bits"),
        (&["--agents", "1"][..], "agents"),
    ] {
        let mut a = args.to_vec();
        a.extend(base);
        let (ok, _, stderr) = run_in(&d, FIG6, &a);
        assert!(!ok, "{args:?} accepted");
        assert!(stderr.contains(word), "{args:?}: {stderr}");
    }
    assert!(!d.join("data").exists(), "a refused game wrote results");
    let mut a = vec!["--agents", "2", "--numbers", "3", "--bits", "2", "--flip-prob", "0.25"];
    a.extend(base);
    let (ok, stdout, stderr) = run_in(&d, FIG6, &a);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("Matrix game N = 2, M = 3, 2 bits, channel bit-flip(p=0.25, k=1)"),
        "{stdout}"
    );
    let cfg: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("data/fig6_simple_matrix.config.json")).unwrap()).unwrap();
    let game = &cfg["figure"]["task"]["matrix"];
    assert_eq!(
        (game["agents"].as_u64(), game["numbers"].as_u64()),
        (Some(2), Some(3)),
        "{cfg}"
    );
    assert_eq!(game["channel"]["bit-flip"]["p"].as_f64(), Some(0.25), "{cfg}");
}

const EVALUATE: &str = env!("CARGO_BIN_EXE_evaluate");

/// The last `eval_return` of a run's table.
fn final_return(table: &Path) -> f64 {
    let text = fs::read_to_string(table).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "eval_return").unwrap();
    lines.last().unwrap().split(',').nth(col).unwrap().parse().unwrap()
}

/// The printed mean return of `evaluate`.
fn printed_return(stdout: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("mean return"))
        .expect("a return line");
    line.rsplit(' ').next().unwrap().parse().unwrap()
}

/// Trains one short run of `bin` and replays its final evaluation with
/// `evaluate --final`: the return is the run table's last one (to the digits
/// printed) and `evaluate` checks it bit for bit.
fn final_evaluation_replays(bin: &str, binary: &str, unit: &str, extra: &[&str]) -> (common::Tmp, String) {
    let d = common::tmp(&format!("disco-eco-eval-{binary}"));
    let out = d.to_str().unwrap();
    let mut a = vec!["--seeds", "1", "--units", unit, "--no-recording", "--out-dir", out];
    a.extend(extra);
    let (ok, _, stderr) = run_in(&d, bin, &a);
    assert!(ok, "{stderr}");
    let nets = d.join(format!("data/networks/{binary}/{unit}-seed0.json"));
    let (ok, stdout, stderr) = run_in(
        &d,
        EVALUATE,
        &[nets.to_str().unwrap(), "--final", "--recording", "e.rrd"],
    );
    assert!(ok, "{stderr}");
    assert!(stdout.contains("replayed exactly"), "{stdout}");
    let table = d.join(format!("data/runs/{binary}/{unit}-seed0.csv"));
    let (ours, theirs) = (printed_return(&stdout), final_return(&table));
    assert!((ours - theirs).abs() < 1e-3, "evaluate {ours} vs the table's {theirs}");
    (d, nets.to_str().unwrap().to_string())
}

#[test]
fn evaluate_replays_a_matrix_run_and_takes_another_channel() {
    let (d, nets) = final_evaluation_replays(FIG6, "fig6_simple_matrix", "st-gs", &["--iterations", "600"]);
    // The recording: named after the run, the episodes' table and the protocol.
    let all = chunks(&d.join("e.rrd"));
    assert!(text_at(&all, "/__properties").contains("evaluate st-gs-seed0"));
    assert!(text_at(&all, "/episodes/table").contains("| agent | number | message sent | answer | reward |"));
    assert!(all.iter().any(|c| c.entity_path().to_string() == "/protocol/received"));
    // Another channel: every message corrupted, so the protocol as received differs.
    let (ok, stdout, stderr) = run_in(
        &d,
        EVALUATE,
        &[&nets, "--flip-prob", "1", "--flip-bits", "2", "--no-recording"],
    );
    assert!(ok, "{stderr}");
    assert!(stdout.contains("channel bit-flip(p=1, k=2)"), "{stdout}");
    // A channel the message cannot carry is refused.
    let (ok, _, stderr) = run_in(
        &d,
        EVALUATE,
        &[&nets, "--flip-prob", "0.5", "--flip-bits", "3", "--no-recording"],
    );
    assert!(!ok && stderr.contains("flip-bits"), "{stderr}");
}

#[test]
fn evaluate_replays_a_speaker_listener_run_with_its_animation() {
    let (d, _) = final_evaluation_replays(
        env!("CARGO_BIN_EXE_fig9_speaker_listener"),
        "fig9_speaker_listener",
        "dru",
        &["--iterations", "400", "--learning-starts", "100"],
    );
    let all = chunks(&d.join("e.rrd"));
    let listener: Vec<&Chunk> = all
        .iter()
        .filter(|c| c.entity_path().to_string() == "/episodes/episode0/listener")
        .collect();
    let steps: usize = listener.iter().map(|c| c.num_rows()).sum();
    assert_eq!(steps, 26, "the start and 25 steps of the listener");
    assert!(text_at(&all, "/episodes/episode0/listener").contains("heard"));
}

/// Files that are not saved runs are clear errors naming the file.
#[test]
fn evaluate_refuses_what_is_not_a_saved_run() {
    let d = common::tmp("disco-eco-bad");
    let run = "\"unit\": \"ste\", \"seed\": 1, \"iterations\": 5, \"setup\": {}";
    let cases: [(&str, String, &str); 5] = [
        ("garbage.json", "not json at all".into(), "not JSON"),
        (
            "table.json",
            "{\"format\": 4, \"points\": []}".into(),
            "not a saved run",
        ),
        (
            "old.json",
            format!("{{\"format\": 1, {run}}}"),
            "not a saved run of any task",
        ),
        (
            "tagged.json",
            format!("{{\"format\": 2, \"task\": \"matrix\", {run}}}"),
            "not a saved Matrix run",
        ),
        (
            "game.json",
            format!("{{\"format\": 2, \"task\": \"coin_game\", {run}}}"),
            "coin_game",
        ),
    ];
    for (name, text, word) in cases {
        let p = d.join(name);
        fs::write(&p, text).unwrap();
        let (ok, _, stderr) = run_in(&d, EVALUATE, &[p.to_str().unwrap(), "--no-recording"]);
        assert!(!ok, "{name} accepted");
        assert!(stderr.contains(word) && stderr.contains(name), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let (ok, _, stderr) = run_in(&d, EVALUATE, &["missing.json"]);
    assert!(!ok && stderr.contains("missing.json"), "{stderr}");
}

/// A sweep's recording: whole-run time ranges and legends set on its
/// time-series views (in the blueprint), and at most the recorded share of
/// evaluation points (scalars 250, messages 100 per run; always the last).
#[test]
fn sweep_recording_shows_whole_runs_and_keeps_a_bounded_share_of_points() {
    let d = common::tmp("disco-eco-thin");
    let out = d.to_str().unwrap();
    let args = [
        "--units",
        "ste",
        "--seeds",
        "1",
        "--iterations",
        "600",
        "--eval-every",
        "2",
        "--out-dir",
        out,
        "--recording",
        "r.rrd",
    ];
    let (ok, _, stderr) = run_in(&d, FIG6, &args);
    assert!(ok, "{stderr}");
    let all = chunks(&d.join("r.rrd"));
    let rows = |path: &str| -> usize {
        all.iter()
            .filter(|c| !c.is_static() && c.entity_path().to_string() == path)
            .map(|c| c.num_rows())
            .sum()
    };
    // 300 evaluations: every 2nd one's scalars (150), every 3rd one's messages (100).
    assert_eq!(rows("/eval/return/ste/seed0"), 150);
    assert_eq!(rows("/messages/ste/seed0"), 100);
    let paths: Vec<String> = all.iter().map(|c| c.entity_path().to_string()).collect();
    let axes = paths
        .iter()
        .filter(|p| p.starts_with("/view/") && p.ends_with("/TimeAxis"))
        .count();
    let legends = paths
        .iter()
        .filter(|p| p.starts_with("/view/") && p.ends_with("/PlotLegend"))
        .count();
    // The Returns tab's 4 time-series views (mean ± std, per run, the
    // amplitude's mean, the TD loss), Communication's 4 (amplitude, entropy,
    // consistency, influence) and Mechanism's 6 (train- and eval-mode return,
    // gradient cosine, bias and variance as clipped log10, the exact norm: a
    // Matrix game has them).
    assert_eq!((axes, legends), (14, 14), "every time-series view: {paths:?}");
    // The bias is drawn as clipped log10 beside its raw series; STE's
    // variance is 0, whose log is not drawn.
    assert_eq!(rows("/grad/bias_log10/ste/seed0"), rows("/grad/bias/ste/seed0"));
    assert!(rows("/grad/bias_log10/ste/seed0") > 0);
    assert_eq!(rows("/grad/variance_log10/ste/seed0"), 0);
    // The table keeps every point.
    let table = fs::read_to_string(d.join("data/runs/fig6_simple_matrix/ste-seed0.csv")).unwrap();
    assert_eq!(table.lines().count(), 301);
}

/// `noise_sweep`: one sweep per channel (p = 0 once), a table and a figure,
/// resumable (a rerun trains nothing), and bad channels refused first.
#[test]
fn noise_sweep_tabulates_every_channel_and_resumes() {
    let bin = env!("CARGO_BIN_EXE_noise_sweep");
    let d = common::tmp("disco-eco-noise");
    let out = d.to_str().unwrap();
    let base = [
        "--units",
        "ste,no-comm",
        "--seeds",
        "1",
        "--iterations",
        "200",
        "--no-recording",
        "--out-dir",
        out,
    ];
    for (args, word) in [
        (&["--flips", "4"][..], "flip-bits"),
        (&["--probs", "1.5"][..], "flip-prob"),
    ] {
        let mut a = args.to_vec();
        a.extend(base);
        let (ok, _, stderr) = run_in(&d, bin, &a);
        assert!(!ok && stderr.contains(word), "{args:?}: {stderr}");
    }
    assert!(!d.join("data").exists(), "a refused sweep wrote results");
    let mut a = vec!["--probs", "0,0.5", "--flips", "1,2"];
    a.extend(base);
    let (ok, stdout, stderr) = run_in(&d, bin, &a);
    assert!(ok, "{stderr}");
    let md = fs::read_to_string(d.join("noise_sweep.md")).unwrap();
    // p = 0 once, p = 0.5 with k = 1 and 2; two units each.
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| 0")).collect();
    assert_eq!(rows.len(), 6, "{md}");
    assert!(md.contains("| 0.5 | 2 | 0.000 | ste |"), "{md}");
    assert!(d.join("figures/noise_sweep.png").exists());
    assert!(d.join("data/noise_p0.5_k2.csv").exists(), "{stdout}");
    let (ok, again, stderr) = run_in(&d, bin, &a);
    assert!(ok, "{stderr}");
    for name in ["noise_p0_k1", "noise_p0.5_k1", "noise_p0.5_k2"] {
        assert!(
            again.contains(&format!("{name}: 2 of 2 runs found on disk (same config), 0 to train")),
            "{again}"
        );
    }
    assert_eq!(
        fs::read_to_string(d.join("noise_sweep.md")).unwrap(),
        md,
        "a resumed sweep changed its table"
    );
}
