//! A sweep's recording: every entity path of the suite ([`Entities`]), the
//! sweep's blueprint and notebook page, and the logging of runs, live (one
//! evaluation point at a time, as training goes) or loaded from disk (each
//! run's columns sent in bulk with `send_columns`).
//!
//! Entity paths name a metric as the tables do ([`crate::schema`]):
//! `eval/return/<unit>/seed<k>` for the column `eval_return`.

use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Spatial2DView, Tabs, TensorView, TextDocumentView, TimeSeriesView,
};
use rerun::datatypes::{TensorBuffer, TensorData};

use crate::communication::diagnostics::{log10_ratio, LOG_RATIO_CLIP};
use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result};
use crate::experiments::sweep::{Figure, FinishedRun, Job, SweepArgs};
use crate::learning::task::Scene;
use crate::recording::record::{config_markdown, Layout, Recorder, RecordingInfo, ViewProperties, TIMELINE};
use crate::schema::{EvalPoint, Metric, METRICS};

/// Every Rerun entity path the suite writes, in one place.
#[derive(Debug, Clone, Copy)]
pub struct Entities;

impl Entities {
    /// The notebook page.
    pub const NOTEBOOK: &'static str = "notebook";

    /// One run's series of a metric: `eval/return/<unit>/seed<k>`.
    pub fn run_metric(m: &Metric, unit: UnitKind, k: usize) -> String {
        format!("{}/{unit}/seed{k}", m.entity())
    }

    /// One run's series of a bias or variance ratio as it is drawn
    /// ([`log10_ratio`]): `grad/bias_log10/<unit>/seed<k>` for the column `grad_bias`.
    pub fn run_log_ratio(column: &str, unit: UnitKind, k: usize) -> String {
        format!("{}_log10/{unit}/seed{k}", crate::schema::entity_of(column))
    }

    /// The root of a ratio's log10 series (a view's origin): `/grad/bias_log10`.
    pub fn log_ratio_root(column: &str) -> String {
        format!("/{}_log10", crate::schema::entity_of(column))
    }

    /// The root of a metric's per-run series (a view's origin): `/eval/return`.
    pub fn metric_root(column: &str) -> String {
        format!("/{}", crate::schema::entity_of(column))
    }

    /// A run's evaluation messages: `messages/<unit>/seed<k>`.
    pub fn messages(unit: UnitKind, k: usize) -> String {
        format!("messages/{unit}/seed{k}")
    }

    /// A run's protocol, `what` = `sent` or `received`: `protocol/sent/<unit>/seed<k>`.
    pub fn protocol(what: &str, unit: UnitKind, k: usize) -> String {
        format!("protocol/{what}/{unit}/seed{k}")
    }

    /// A unit's protocol in a figure of one run per unit (Fig. 11): `protocol/sent/<unit>`.
    pub fn unit_protocol(what: &str, unit: UnitKind) -> String {
        format!("protocol/{what}/{unit}")
    }

    /// A run's scene: `scene/<unit>/seed<k>`.
    pub fn scene(unit: UnitKind, k: usize) -> String {
        format!("scene/{unit}/seed{k}")
    }

    /// A unit's curve over seeds of a metric, `stat` = `mean`, `plus_std` or
    /// `minus_std`: `summary/eval/return/<unit>/mean`.
    pub fn summary(column: &str, unit: UnitKind, stat: &str) -> String {
        format!("summary/{}/{unit}/{stat}", crate::schema::entity_of(column))
    }

    /// A unit's mean curve of a metric without a band: `summary/comm/amplitude_ewma/<unit>`
    /// (Fig. 8 logs it without the `summary/` prefix: [`Self::unit_metric`]).
    pub fn summary_mean(column: &str, unit: UnitKind) -> String {
        format!("summary/{}/{unit}", crate::schema::entity_of(column))
    }

    /// A unit's series of a metric (Fig. 8): `comm/amplitude_ewma/<unit>`.
    pub fn unit_metric(column: &str, unit: UnitKind) -> String {
        format!("{}/{unit}", crate::schema::entity_of(column))
    }

    /// A response histogram (Figs. 2-5): `hist/<mode>/x_<|x|>/<sign>`.
    pub fn histogram(mode: &str, magnitude: f32, sign: &str) -> String {
        format!("hist/{mode}/x_{magnitude}/{sign}")
    }

    /// The root of one input's histograms (a view's origin): `/hist/<mode>/x_<|x|>`.
    pub fn histogram_root(mode: &str, magnitude: f32) -> String {
        format!("/hist/{mode}/x_{magnitude}")
    }
}

/// The metrics that get a per-run series style and a view of their own.
const STYLED: [&str; 9] = [
    "eval_return",
    "train_loss",
    "comm_amplitude",
    "message_entropy",
    "speaker_consistency",
    "causal_influence",
    "eval_train_mode_return",
    "grad_cosine",
    "grad_norm",
];

/// The ratios whose spikes (10^70 where the exact gradient vanishes) would
/// flatten every other curve: besides their raw series, the recording keeps
/// them as the mechanism PNG draws them, log10 clipped ([`log10_ratio`]), and
/// its views show those.
const LOG_RATIOS: [&str; 2] = ["grad_bias", "grad_variance"];

fn rec_err(e: impl std::fmt::Display) -> DiscoError {
    DiscoError::Recording(e.to_string())
}

/// Most evaluation points per run whose scalars the recording keeps (the
/// tables keep every one): 250 points draw a run's shape, and a 100k-iteration
/// figure of 35 runs stays a recording of a few MB that opens in seconds.
pub const RECORDED_POINTS: usize = 250;

/// Most evaluations per run whose messages the recording keeps (the final
/// protocols are always kept whole).
pub const RECORDED_MESSAGES: usize = 100;

/// A sweep's open recording.
#[derive(Debug)]
pub struct RunLog {
    rec: Recorder,
    /// Iterations between the evaluation points kept (scalars, messages).
    strides: (usize, usize),
    /// The runs' last iteration (always kept).
    last: usize,
}

/// The stride, in iterations, that keeps at most `keep` of a run's evaluations.
fn stride(iterations: usize, eval_every: usize, keep: usize) -> usize {
    let evaluations = iterations.div_ceil(eval_every.max(1));
    eval_every.max(1) * evaluations.div_ceil(keep.max(1)).max(1)
}

impl RunLog {
    /// Opens the sweep's recording (or a disabled one for `--no-recording`),
    /// lays out its views, writes the notebook page and styles every series.
    pub fn open(fig: &Figure, sweep: &SweepArgs, jobs: &[Job]) -> Result<Self> {
        let rec = if sweep.no_recording {
            Recorder::disabled()
        } else {
            let path = sweep.viewer.file(sweep.recording.as_deref())?.unwrap_or_else(|| {
                if sweep.shard.is_whole() {
                    crate::recording::record::default_path(fig.binary)
                } else {
                    let name = format!("{}.shard{}of{}", fig.binary, sweep.shard.index, sweep.shard.count);
                    crate::recording::record::default_path(&name)
                }
            });
            let info = recording_info(fig, sweep);
            Recorder::open(&sweep.viewer, &path, &info, blueprint(fig, &sweep.units))?
        };
        let (its, every) = (fig.train.iterations, fig.train.eval_every);
        let log = Self {
            rec,
            strides: (
                stride(its, every, RECORDED_POINTS),
                stride(its, every, RECORDED_MESSAGES),
            ),
            last: its,
        };
        log.notebook(fig, sweep, jobs, None)?;
        log.styles(&sweep.units, sweep.seeds)?;
        Ok(log)
    }

    fn styles(&self, units: &[UnitKind], seeds: usize) -> Result<()> {
        for &u in units {
            for k in 0..seeds {
                let name = format!("{} seed {k}", u.label());
                for column in STYLED {
                    let m = Metric::by_column(column).expect("a schema column");
                    self.rec
                        .series_style(&Entities::run_metric(m, u, k), &name, u.color(), 1.0)?;
                }
                for column in LOG_RATIOS {
                    self.rec
                        .series_style(&Entities::run_log_ratio(column, u, k), &name, u.color(), 1.0)?;
                }
            }
            let name = |side: &str| format!("{} {side}", u.label());
            self.rec.series_style(
                &Entities::summary("eval_return", u, "mean"),
                &name("mean"),
                u.color(),
                3.0,
            )?;
            for side in ["plus_std", "minus_std"] {
                self.rec
                    .series_style(&Entities::summary("eval_return", u, side), &name(side), u.color(), 0.7)?;
            }
            self.rec.series_style(
                &Entities::summary_mean("comm_amplitude_ewma", u),
                u.label(),
                u.color(),
                2.0,
            )?;
        }
        Ok(())
    }

    /// (Re)writes the notebook page; `outcome` once the sweep is done.
    pub fn notebook(&self, fig: &Figure, sweep: &SweepArgs, jobs: &[Job], outcome: Option<&str>) -> Result<()> {
        self.rec
            .markdown(Entities::NOTEBOOK, &notebook(fig, sweep, jobs, outcome))
    }

    /// One evaluation point of a run being trained, with its messages.
    /// Only every [`RECORDED_POINTS`]-th share of the points (and of the
    /// messages, [`RECORDED_MESSAGES`]) is kept, and always the last.
    pub fn point(&self, job: &Job, p: &EvalPoint, messages: &ndarray::Array2<u8>) -> Result<()> {
        let (u, k) = (job.unit, job.seed_index);
        self.rec.set_iteration(p.iteration);
        if self.kept(p.iteration, self.strides.0) {
            for (path, v) in recorded_values(p, u, k) {
                self.rec.scalar(&path, v)?;
            }
        }
        if self.kept(p.iteration, self.strides.1) {
            self.message_tensor(&Entities::messages(u, k), messages)?;
        }
        Ok(())
    }

    /// Whether the evaluation at `iteration` is kept at `stride`.
    fn kept(&self, iteration: usize, stride: usize) -> bool {
        iteration.is_multiple_of(stride) || iteration == self.last
    }

    fn message_tensor(&self, path: &str, messages: &ndarray::Array2<u8>) -> Result<()> {
        self.rec.matrix(
            path,
            messages.nrows(),
            messages.ncols(),
            messages.iter().map(|&b| f32::from(b)).collect(),
            ["agent x episode", "bit"],
            false,
        )
    }

    /// A run loaded from disk: every metric's series and every evaluation's
    /// messages, each sent as one column chunk on the `iteration` timeline.
    pub fn loaded_run(&self, run: &FinishedRun) -> Result<()> {
        let (u, k) = (run.job.unit, run.job.seed_index);
        let stream = self.rec.stream();
        let kept: Vec<&EvalPoint> = run
            .points
            .iter()
            .filter(|p| self.kept(p.iteration, self.strides.0))
            .collect();
        // Each series is one column chunk; a point's value enters its series
        // only where it is finite, as [`Self::point`] logs it.
        let mut series: std::collections::BTreeMap<String, (Vec<i64>, Vec<f64>)> = Default::default();
        for p in &kept {
            for (path, v) in recorded_values(p, u, k) {
                let (its, vals) = series.entry(path).or_default();
                its.push(p.iteration as i64);
                vals.push(v);
            }
        }
        for (path, (its, vals)) in series {
            let times = rerun::TimeColumn::new_sequence(TIMELINE, its);
            let cols = rerun::Scalars::new(vals).columns_of_unit_batches().map_err(rec_err)?;
            stream.send_columns(path, [times], cols).map_err(rec_err)?;
        }
        let n = run.eval_messages.len().min(run.points.len());
        let kept: Vec<usize> = (0..n)
            .filter(|&i| self.kept(run.points[i].iteration, self.strides.1))
            .collect();
        if !kept.is_empty() {
            let its: Vec<i64> = kept.iter().map(|&i| run.points[i].iteration as i64).collect();
            let data: Vec<TensorData> = kept
                .iter()
                .map(|&i| &run.eval_messages[i])
                .map(|m| {
                    TensorData::new(
                        vec![m.nrows() as u64, m.ncols() as u64],
                        TensorBuffer::F32(m.iter().map(|&b| f32::from(b)).collect::<Vec<_>>().into()),
                    )
                    .with_dim_names(["agent x episode", "bit"])
                })
                .collect();
            let times = rerun::TimeColumn::new_sequence(TIMELINE, its);
            let cols = rerun::Tensor::update_fields()
                .with_many_data(data)
                .columns_of_unit_batches()
                .map_err(rec_err)?;
            stream
                .send_columns(Entities::messages(u, k), [times], cols)
                .map_err(rec_err)?;
        }
        Ok(())
    }

    /// A run's final protocol (as sent and as received) at the last iteration.
    pub fn protocol(&self, run: &FinishedRun, iteration: usize, axes: [&str; 2]) -> Result<()> {
        let (u, k) = (run.job.unit, run.job.seed_index);
        self.rec.set_iteration(iteration);
        for (what, m) in [("sent", &run.sent_codes), ("received", &run.received_codes)] {
            self.rec.matrix(
                &Entities::protocol(what, u, k),
                m.nrows(),
                m.ncols(),
                m.iter().map(|&c| c as f32).collect(),
                axes,
                true,
            )?;
        }
        Ok(())
    }

    /// A unit's evaluation-return curve over seeds (iteration, mean, std).
    pub fn return_curve(&self, unit: UnitKind, curve: &[(usize, f64, f64)]) -> Result<()> {
        for &(it, mean, sd) in curve.iter().filter(|c| self.kept(c.0, self.strides.0)) {
            self.rec.set_iteration(it);
            self.rec.scalar(&Entities::summary("eval_return", unit, "mean"), mean)?;
            self.rec
                .scalar(&Entities::summary("eval_return", unit, "plus_std"), mean + sd)?;
            self.rec
                .scalar(&Entities::summary("eval_return", unit, "minus_std"), mean - sd)?;
        }
        Ok(())
    }

    /// A unit's amplitude (EWMA) curve, mean over seeds.
    pub fn amplitude_curve(&self, unit: UnitKind, curve: &[(usize, f64, f64)]) -> Result<()> {
        for &(it, mean, _) in curve.iter().filter(|c| self.kept(c.0, self.strides.0)) {
            self.rec.set_iteration(it);
            self.rec
                .scalar(&Entities::summary_mean("comm_amplitude_ewma", unit), mean)?;
        }
        Ok(())
    }

    /// Draws a scene: landmarks (the goal larger), the listener's path and its end.
    pub fn scene(&self, job: &Job, scene: &Scene) -> Result<()> {
        let path = Entities::scene(job.unit, job.seed_index);
        let stream = self.rec.stream();
        stream
            .log(format!("{path}/landmarks"), &landmark_points(scene))
            .map_err(rec_err)?;
        stream
            .log(
                format!("{path}/listener_path"),
                &rerun::LineStrips2D::new([scene.path.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()])
                    .with_colors([rerun::Color::from_rgb(60, 60, 60)]),
            )
            .map_err(rec_err)?;
        if let Some(end) = scene.path.last() {
            stream
                .log(
                    format!("{path}/listener"),
                    &rerun::Points2D::new([(end[0], end[1])])
                        .with_radii([0.075])
                        .with_colors([rerun::Color::from_rgb(64, 64, 64)]),
                )
                .map_err(rec_err)?;
        }
        Ok(())
    }

    /// Whether anything logged is kept (not `--no-recording`): what only the
    /// recording shows need not be read or computed otherwise.
    pub fn records(&self) -> bool {
        self.rec.stream().is_enabled()
    }

    /// Blocks until everything logged so far is with the sink (the file or
    /// the viewer), so that logging a sweep's runs in quick succession does
    /// not queue them all in memory.
    pub fn flush(&self) -> Result<()> {
        self.rec.stream().flush_blocking().map_err(rec_err)
    }

    /// Flushes and moves the recording into place; returns its path.
    pub fn finish(self) -> Result<Option<std::path::PathBuf>> {
        self.rec.finish()
    }
}

/// What the recording keeps of one evaluation point of run (`u`, seed `k`):
/// every metric's finite value at its entity path, and the bias and variance
/// ratios again as clipped log10 ([`LOG_RATIOS`]).
fn recorded_values(p: &EvalPoint, u: UnitKind, k: usize) -> Vec<(String, f64)> {
    let raw = METRICS.iter().map(|m| (Entities::run_metric(m, u, k), (m.get)(p)));
    let logged = LOG_RATIOS.iter().map(|&c| {
        let m = Metric::by_column(c).expect("a schema column");
        (Entities::run_log_ratio(c, u, k), log10_ratio((m.get)(p)))
    });
    raw.chain(logged).filter(|(_, v)| v.is_finite()).collect()
}

fn tensor_tabs(units: &[UnitKind], root: &str, title: &str) -> Tabs {
    Tabs::new(
        units
            .iter()
            .map(|u| {
                TensorView::new(format!("{title}: {}", u.label()))
                    .with_origin(format!("/{root}/{}/seed0", u.name()))
                    .into()
            })
            .collect::<Vec<_>>(),
    )
}

/// A scene's landmarks in their colours, the goal drawn larger.
pub fn landmark_points(scene: &Scene) -> rerun::Points2D {
    let to_u8 = |c: f64| (c * 255.0) as u8;
    let colors: Vec<rerun::Color> = scene
        .colors
        .iter()
        .map(|c| rerun::Color::from_rgb(to_u8(c[0]), to_u8(c[1]), to_u8(c[2])))
        .collect();
    let radii: Vec<f32> = (0..scene.landmarks.len())
        .map(|i| if i == scene.goal { 0.08 } else { 0.04 })
        .collect();
    rerun::Points2D::new(scene.landmarks.iter().map(|p| (p[0], p[1])))
        .with_colors(colors)
        .with_radii(radii)
}

/// A time-series view of whole runs; views of many series (per run: one per
/// unit and seed, 35 in a figure; mean ± std: 21) hide their legend, whose
/// entries would cover the curves (hovering a curve names it; the notebook
/// names each unit's colour).
fn series_view(props: &mut ViewProperties, title: &str, origin: String) -> ContainerLike {
    // Only the amplitude's one curve per unit keeps a legend (7 entries); the
    // return's mean ± std is 21 series, its colours named in the notebook.
    let legend = origin == "/summary/comm/amplitude_ewma";
    props.series(TimeSeriesView::new(title).with_origin(origin), legend)
}

/// One per-run time-series view per (title, table column).
fn run_views(p: &mut ViewProperties, views: &[(&str, &str)]) -> Vec<ContainerLike> {
    views
        .iter()
        .map(|&(title, column)| series_view(p, title, Entities::metric_root(column)))
        .collect()
}

/// The mechanism tab (issue 15: why the units differ): the train/eval gap
/// (the greedy return with the units in training mode beside the
/// evaluation-mode return) and, where the task has them, the gradient
/// diagnostics, the bias and variance as the mechanism PNG draws them (log10,
/// clipped).
fn mechanism_views(p: &mut ViewProperties, fig: &Figure) -> Vec<ContainerLike> {
    let mut views = run_views(
        p,
        &[
            (
                "Return with the units in training mode (train/eval gap), per run",
                "eval_train_mode_return",
            ),
            ("Return with the units in evaluation mode, per run", "eval_return"),
        ],
    );
    if fig.task.has_gradient_diagnostics() {
        views.extend(run_views(
            p,
            &[("Gradient estimate vs exact: cosine, per run", "grad_cosine")],
        ));
        let clip = LOG_RATIO_CLIP;
        for (title, column) in [
            (
                format!("Gradient bias, log10 ||E g_est - g|| / ||g||, clipped at ±{clip}, per run"),
                "grad_bias",
            ),
            (
                format!("Gradient variance, log10 tr Cov / ||g||^2, clipped at ±{clip} (STE: 0, not drawn), per run"),
                "grad_variance",
            ),
        ] {
            views.push(series_view(p, &title, Entities::log_ratio_root(column)));
        }
        views.extend(run_views(
            p,
            &[("Exact gradient norm ||g|| per sender, per run", "grad_norm")],
        ));
    }
    views
}

/// Views in a grid two wide: on a 1600-pixel window every view is about
/// 800 pixels wide (a third of the window at the narrowest).
fn grid(name: &str, views: Vec<ContainerLike>) -> ContainerLike {
    Grid::new(views).with_grid_columns(2).with_name(name).into()
}

/// The sweep's layout: one tab per topic, each a grid two views wide, the
/// side panels collapsed (the views get the window's width):
/// - Returns (first): the notebook, the mean ± std over seeds (logged as soon
///   as a unit's seeds are all done), the per-run returns, the amplitude's
///   mean over seeds and the TD loss;
/// - Communication: the amplitude per run and the communication metrics;
/// - Mechanism: [`mechanism_views`];
/// - Messages and protocols: seed 0's messages and final protocol per unit,
///   and (if any) its scenes.
fn blueprint(fig: &Figure, units: &[UnitKind]) -> Layout {
    use rerun::blueprint::components::PanelState;
    use rerun::blueprint::{BlueprintPanel, SelectionPanel, TimePanel};
    let mut props = ViewProperties::default();
    let p = &mut props;
    let returns = vec![
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        series_view(
            p,
            "Evaluation return, mean ± std over seeds",
            "/summary/eval/return".into(),
        ),
        series_view(p, "Evaluation return per run", Entities::metric_root("eval_return")),
        series_view(
            p,
            "Communication amplitude mean |x| (EWMA), mean over seeds",
            "/summary/comm/amplitude_ewma".into(),
        ),
        series_view(p, "TD loss per run", Entities::metric_root("train_loss")),
    ];
    let communication = run_views(
        p,
        &[
            ("Communication amplitude mean |x|, per run", "comm_amplitude"),
            ("Message entropy H(m), bits, per run", "message_entropy"),
            (
                "Speaker consistency I(observation; m), bits, per run",
                "speaker_consistency",
            ),
            (
                "Causal influence of a message on the action, bits, per run",
                "causal_influence",
            ),
        ],
    );
    let mut messages: Vec<ContainerLike> = vec![
        tensor_tabs(
            units,
            "messages",
            "Evaluation messages (rows: agent x episode, cols: bits)",
        )
        .into(),
        tensor_tabs(units, "protocol/sent", "Protocol, input x message").into(),
    ];
    if fig.task.has_scenes() {
        let views: Vec<ContainerLike> = units
            .iter()
            .map(|&u| {
                Spatial2DView::new(format!("Listener's path: {}", u.label()))
                    .with_origin(format!("/{}", Entities::scene(u, 0)))
                    .into()
            })
            .collect();
        messages.push(Tabs::new(views).into());
    }
    let tabs = Tabs::new([
        grid("Returns", returns),
        grid("Communication", communication),
        grid("Mechanism", mechanism_views(p, fig)),
        grid("Messages and protocols", messages),
    ]);
    let blueprint = Blueprint::new(tabs)
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed));
    props.layout(blueprint)
}

/// A sweep recording's name and properties: the binary (and shard), the
/// experiment, units, seeds and a hash of the figure's config.
pub fn recording_info(fig: &Figure, sweep: &SweepArgs) -> RecordingInfo {
    let name = if sweep.shard.is_whole() {
        fig.binary.to_string()
    } else {
        format!("{} shard {}/{}", fig.binary, sweep.shard.index, sweep.shard.count)
    };
    let units: Vec<&str> = sweep.units.iter().map(|u| u.name()).collect();
    let config = serde_json::to_string(fig).unwrap_or_default();
    RecordingInfo {
        name,
        properties: vec![
            ("binary", fig.binary.to_string()),
            ("experiment", fig.experiment.to_string()),
            ("task", fig.task.describe()),
            ("units", units.join(",")),
            ("seeds", sweep.seeds.to_string()),
            ("base_seed", sweep.base_seed.to_string()),
            (
                "config_hash",
                format!("{:016x}", crate::rng::derive_seed(0, &[&config])),
            ),
        ],
    }
}

/// The figure's notebook page.
fn notebook(fig: &Figure, sweep: &SweepArgs, jobs: &[Job], outcome: Option<&str>) -> String {
    let mut s = format!(
        "# {}\n\n**Binary** `{}` · **experiment** `{}` · {}\n\n",
        fig.title,
        fig.binary,
        fig.experiment,
        fig.task.describe()
    );
    s.push_str(&format!("## The paper's words\n\n*“{}”*\n\n", fig.paper_words));
    s.push_str("## Outcome\n\n");
    s.push_str(outcome.unwrap_or("*Running…* (this page is rewritten when the sweep finishes)\n"));
    s.push_str(&format!(
        "\n## How to read this recording\n\n- **Evaluation return**: greedy actions, units in evaluation mode, every \
         {} iterations over {} episodes. The top-right view is the mean over seeds (thick) with mean ± std (thin).\n",
        fig.train.eval_every, fig.train.eval_episodes
    ));
    s.push_str(&format!(
        "- **Colours** (every view; hover a curve for its unit and seed): {}.\n",
        sweep
            .units
            .iter()
            .map(|u| format!("{} {}", u.label(), u.color_name()))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.push_str(READING_GUIDE);
    s.push_str(&format!(
        "## Configuration (ours: the paper gives none)\n\nUnits: {}; {} seeds each; base seed {}.\n\n",
        sweep.units.iter().map(|u| u.label()).collect::<Vec<_>>().join(", "),
        sweep.seeds,
        sweep.base_seed
    ));
    s.push_str(&config_markdown("Trainer", &*fig.train));
    s.push_str(&config_markdown("Environment", &fig.task.to_json()));
    s.push_str(&format!(
        "\nRun seeds: {}\n",
        jobs.iter()
            .map(|j| format!("{}#{}={}", j.unit, j.seed_index, j.seed))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s
}

const READING_GUIDE: &str = "- **Communication amplitude**: mean |x| of the C-Net's output (the unit's input) during training.\n\
- **Messages**: bits sent in a few evaluation episodes (one row per agent and episode), for seed 0 of each unit; scrub the timeline to watch the code form.\n\
- **Communication metrics** (Lowe et al. 2019), at every evaluation: message entropy H(m), speaker consistency I(observation; m), and the causal influence of one message on its receiver's greedy action (the message set by intervention to each observation's message in turn), all in bits.\n\
- **Protocol**: for each input number (rows), how often each message (columns, bit 0 most significant) was sent at the end of training. The outcome table gives its message entropy and speaker consistency (final protocol) and the final-10% causal influence, mean over seeds.\n\
- **Tabs**: Returns (this page, the returns and the TD loss), Communication (the amplitude and the metrics per run), Mechanism (why the units differ), Messages and protocols.\n\
- **Why the units differ** (the Mechanism tab): the greedy return with the units in training mode (noise and relaxation on) beside the evaluation return, the train/eval gap; and, on the Matrix games and the speaker-listener, each unit's gradient estimate against the exact gradient of the discrete objective on a fixed probe (every message enumerated): cosine of the mean estimate, relative bias ||E g_est - g|| / ||g||, relative variance tr Cov / ||g||^2 (both drawn as log10, clipped at ±6: where the exact gradient vanishes a ratio reaches 10^70).\n\
- **Baselines**: `No comm.` (channel cut: the floor) and `Continuous` (sigmoid(x), no discretization: the ceiling) run through the same trainer.\n\n";

#[cfg(test)]
mod tests {
    use super::*;

    /// A point's bias and variance ratios are kept raw and as the PNG draws
    /// them (clipped log10); what is not finite, or not positive for a log,
    /// is not logged.
    #[test]
    fn ratios_are_recorded_raw_and_as_clipped_log10() {
        let mut p = EvalPoint::zero(100);
        (p.grad_bias, p.grad_variance, p.grad_cosine) = (1e70, 0.0, f64::NAN);
        let v: std::collections::BTreeMap<String, f64> = recorded_values(&p, UnitKind::Ste, 2).into_iter().collect();
        assert_eq!(v["grad/bias/ste/seed2"], 1e70);
        assert_eq!(v["grad/bias_log10/ste/seed2"], LOG_RATIO_CLIP);
        assert_eq!(v["grad/variance/ste/seed2"], 0.0);
        assert!(
            !v.contains_key("grad/variance_log10/ste/seed2"),
            "log10 of 0 is not drawn"
        );
        assert!(!v.contains_key("grad/cosine/ste/seed2"), "NaN is not logged");
        assert_eq!(Entities::log_ratio_root("grad_bias"), "/grad/bias_log10");
        p.grad_variance = 1e-3;
        let v: std::collections::BTreeMap<String, f64> = recorded_values(&p, UnitKind::Ste, 2).into_iter().collect();
        assert_eq!(v["grad/variance_log10/ste/seed2"], -3.0);
    }

    #[test]
    fn strides_keep_at_most_the_recorded_share_of_evaluations() {
        // fig7: 100k iterations, every 100: 1,000 evaluations.
        let s = stride(100_000, 100, RECORDED_POINTS);
        assert_eq!(s, 400);
        assert!(100_000 / s <= RECORDED_POINTS);
        assert_eq!(stride(100_000, 100, RECORDED_MESSAGES), 1000);
        // Short runs keep every evaluation.
        assert_eq!(stride(2_000, 100, RECORDED_POINTS), 100);
        // 1,001 evaluations: the stride rounds up, never keeping more.
        let s = stride(100_100, 100, RECORDED_POINTS);
        assert!(100_100 / s <= RECORDED_POINTS, "{s}");
    }
}
