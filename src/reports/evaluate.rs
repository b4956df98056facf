//! What the `evaluate` binary reports and records of a saved run: the
//! return, the protocol, and the episodes (the Matrix games' inputs,
//! messages and answers; the speaker-listener's listener animated step by
//! step with its goal and the message it heard).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ndarray::Array2;
use rerun::blueprint::{Blueprint, Horizontal, Spatial2DView, TensorView, TextDocumentView, Vertical};

use crate::communication::channel::Channel;
use crate::communication::message::{message_bits, message_index};
use crate::error::{DiscoError, Result};
use crate::experiments::saved::{SavedRun, SavedTag};
use crate::flags::ViewerArgs;
use crate::learning::task::{Evaluation, FinalEvaluation, Protocol, Scene};
use crate::recording::record::{Recorder, RecordingInfo};
use crate::rng::Rng;

/// One evaluation of a saved run.
#[derive(Debug)]
pub struct EvaluationReport {
    /// The saved networks' file.
    pub run: PathBuf,
    /// Its unit, seed and iterations.
    pub header: SavedTag,
    /// The task (`Matrix game N = 10, M = 2, 3 bits, channel ...`).
    pub task: String,
    /// The channel evaluated over.
    pub channel: Channel,
    /// Episodes played.
    pub episodes: usize,
    /// What they measured.
    pub evaluation: Evaluation,
    /// The protocol, counted over its own episodes.
    pub protocol: Protocol,
    /// The final evaluation replayed (`--final`), with the run's own return.
    pub replayed: Option<FinalEvaluation>,
}

impl EvaluationReport {
    /// The report as text (what the binary prints, and the notebook's head).
    pub fn text(&self) -> String {
        let h = &self.header;
        let mut s = String::new();
        let _ = writeln!(s, "run: {}", self.run.display());
        let _ = writeln!(s, "task: {}", self.task);
        let _ = writeln!(
            s,
            "unit {} · seed {} · {} iterations trained · channel {}",
            h.unit.label(),
            h.seed,
            h.iterations,
            self.channel.label()
        );
        let _ = writeln!(
            s,
            "mean return over {} greedy episodes: {:.4}",
            self.episodes, self.evaluation.mean_return
        );
        if let Some(fe) = &self.replayed {
            let same = fe.eval_return.to_bits() == self.evaluation.mean_return.to_bits();
            let _ = writeln!(
                s,
                "the run's final evaluation (iteration {}): {:.4} — {}",
                fe.iteration,
                fe.eval_return,
                if same { "replayed exactly" } else { "DIFFERENT" }
            );
        }
        let _ = writeln!(
            s,
            "protocol ({} messages counted, as sent): observation: its most frequent message (share)",
            self.protocol.sent.sum()
        );
        s
    }
}

/// One line per observation (the first `limit`) of a protocol's counts: its
/// most frequent message as bits and that message's share.
pub fn protocol_lines(counts: &Array2<u64>, limit: usize) -> Vec<String> {
    let bits = counts.ncols().trailing_zeros() as usize;
    let mut out = Vec::new();
    for (obs, row) in counts.rows().into_iter().enumerate().take(limit) {
        let total: u64 = row.sum();
        let (best, n) = row
            .iter()
            .enumerate()
            .max_by_key(|(_, &c)| c)
            .map_or((0, 0), |(i, &c)| (i, c));
        let share = if total == 0 { 0.0 } else { n as f64 / total as f64 };
        out.push(format!(
            "{obs:>4}: {} ({:.1}%)",
            message_bits(best, bits),
            100.0 * share
        ));
    }
    if counts.nrows() > limit {
        out.push(format!("... ({} more observations)", counts.nrows() - limit));
    }
    out
}

/// The evaluation's recording.
#[derive(Debug)]
pub struct Recording {
    rec: Recorder,
}

impl Recording {
    /// Opens it (a file, or a live viewer), with the notebook page and the protocol.
    pub fn open(viewer: &ViewerArgs, path: &Path, report: &EvaluationReport) -> Result<Self> {
        let info = RecordingInfo {
            name: format!(
                "evaluate {}",
                report.run.file_stem().unwrap_or_default().to_string_lossy()
            ),
            properties: vec![
                ("binary", "evaluate".into()),
                ("run", report.run.display().to_string()),
                ("task", report.task.clone()),
                ("unit", report.header.unit.name().into()),
                ("seed", report.header.seed.to_string()),
                ("channel", report.channel.label()),
            ],
        };
        let rec = Recorder::open(viewer, path, &info, blueprint(report))?;
        let mut md = format!("# Evaluation of a saved run\n\n```text\n{}", report.text());
        for line in protocol_lines(&report.protocol.sent, 32) {
            let _ = writeln!(md, "  {line}");
        }
        md.push_str(
            "```\n\nThe protocol views count observation x message over the protocol's episodes \
             (rows: the sender's observation; columns: the message's index, bits most significant first), \
             as sent and as received after the channel. The episodes view steps through the shown \
             episodes on the `episode` timeline (Matrix games) or animates the listener on the `step` \
             timeline (speaker-listener).\n",
        );
        rec.markdown("notebook", &md)?;
        for (what, counts) in [("sent", &report.protocol.sent), ("received", &report.protocol.received)] {
            let data = counts.iter().map(|&c| c as f32).collect();
            rec.matrix(
                &format!("protocol/{what}"),
                counts.nrows(),
                counts.ncols(),
                data,
                ["observation", "message"],
                true,
            )?;
        }
        Ok(Self { rec })
    }

    /// The shown episodes, by task.
    pub fn episodes(&self, run: &SavedRun, report: &EvaluationReport, show: usize, rng: &mut Rng) -> Result<()> {
        match run {
            SavedRun::Matrix(t) => self.matrix_episodes(t, show, rng),
            SavedRun::SpeakerListener(_) => {
                for (k, scene) in report.evaluation.scenes.iter().enumerate().take(show) {
                    let row = report.evaluation.messages.row(k);
                    let sent = row.iter().fold(0, |acc, &b| (acc << 1) | usize::from(b));
                    self.scene(k, scene, &message_bits(sent, row.len()))?;
                }
                Ok(())
            }
            SavedRun::SwitchRiddle(_) => {
                let m = &report.evaluation.messages;
                let data = m.iter().map(|&b| f32::from(b)).collect();
                self.rec.matrix(
                    "episodes/messages",
                    m.nrows(),
                    m.ncols(),
                    data,
                    ["agent x day", "bit"],
                    true,
                )
            }
        }
    }

    /// Matrix episodes on the `episode` timeline: each agent's number, the
    /// message it sent, its answer and its reward.
    fn matrix_episodes(&self, t: &crate::learning::dial::MatrixTrainer, show: usize, rng: &mut Rng) -> Result<()> {
        let (n, bits) = (t.setup().agents, t.setup().bits);
        let played = t.play(show.max(1), rng);
        let stream = self.rec.stream();
        let mut rewards = vec![0.0f32; n];
        for ep in 0..show.max(1) {
            let rows = ep * n..(ep + 1) * n;
            crate::environments::MatrixGame::rewards_into(
                &played.numbers[rows.clone()],
                &played.actions[rows.clone()],
                &mut rewards,
            );
            stream.set_time_sequence("episode", ep as i64);
            let mut md = String::from("| agent | number | message sent | answer | reward |\n|---|---|---|---|---|\n");
            for (a, r) in rows.clone().enumerate() {
                let row = played.sent.row(r);
                let msg = message_bits(message_index(row.as_slice().expect("row-major")), bits);
                let _ = writeln!(
                    md,
                    "| {a} | {} | `{msg}` | {} | {} |",
                    played.numbers[r], played.actions[r], rewards[a]
                );
            }
            self.rec
                .markdown("episodes/table", &md)
                .map_err(|e| DiscoError::Recording(e.to_string()))?;
            let sent: Vec<f32> = rows
                .flat_map(|r| (0..bits).map(move |b| (r, b)))
                .map(|(r, b)| played.sent[[r, b]])
                .collect();
            self.rec
                .matrix("episodes/messages", n, bits, sent, ["agent", "bit"], false)?;
        }
        Ok(())
    }

    /// A speaker-listener episode animated on the `step` timeline.
    fn scene(&self, k: usize, scene: &Scene, message: &str) -> Result<()> {
        let stream = self.rec.stream();
        let root = format!("episodes/episode{k}");
        let labels: Vec<String> = (0..scene.landmarks.len())
            .map(|i| if i == scene.goal { "goal".into() } else { String::new() })
            .collect();
        let err = |e: rerun::RecordingStreamError| DiscoError::Recording(e.to_string());
        stream
            .log_static(
                format!("{root}/landmarks"),
                &crate::recording::runlog::landmark_points(scene).with_labels(labels),
            )
            .map_err(err)?;
        for (step, pos) in scene.path.iter().enumerate() {
            stream.set_time_sequence("step", step as i64);
            stream
                .log(
                    format!("{root}/listener"),
                    &rerun::Points2D::new([(pos[0], pos[1])])
                        .with_radii([0.03])
                        .with_labels([format!("heard {message}")]),
                )
                .map_err(err)?;
            let so_far: Vec<(f32, f32)> = scene.path[..=step].iter().map(|p| (p[0], p[1])).collect();
            stream
                .log(format!("{root}/path"), &rerun::LineStrips2D::new([so_far]))
                .map_err(err)?;
        }
        Ok(())
    }

    /// Flushes and moves the file into place.
    pub fn finish(self) -> Result<Option<PathBuf>> {
        self.rec.finish()
    }
}

/// The notebook beside the protocols and the episodes.
fn blueprint(report: &EvaluationReport) -> Blueprint {
    let episodes: rerun::blueprint::ContainerLike = if report.evaluation.scenes.is_empty() {
        Vertical::new([
            TextDocumentView::new("Episode (inputs, messages, answers)")
                .with_origin("/episodes/table")
                .into(),
            TensorView::new("Messages of the episode")
                .with_origin("/episodes/messages")
                .into(),
        ])
        .into()
    } else {
        Vertical::new(
            (0..report.evaluation.scenes.len())
                .map(|k| {
                    Spatial2DView::new(format!("Episode {k}"))
                        .with_origin(format!("/episodes/episode{k}"))
                        .into()
                })
                .collect::<Vec<_>>(),
        )
        .into()
    };
    Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        Vertical::new([
            TensorView::new("Protocol as sent").with_origin("/protocol/sent").into(),
            TensorView::new("Protocol as received")
                .with_origin("/protocol/received")
                .into(),
        ])
        .into(),
        episodes,
    ]))
    .with_auto_views(false)
}
