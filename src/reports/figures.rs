//! The pictures of figures: every sweep's curves and protocols
//! ([`sweep_figures`]), and the figures made from other figures' results:
//! Fig. 8 (the amplitude columns of Fig. 7's table) and Fig. 11 (the networks
//! Fig. 10 saved). Their binaries and `reproduce` call these.

use std::path::{Path, PathBuf};

use polars::prelude::ChunkApply;
use rerun::blueprint::{Blueprint, Grid, Horizontal, TensorView, TextDocumentView, TimeSeriesView};

use crate::communication::diagnostics::log10_ratio;
use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result, Tabled as _};
use crate::experiments::registry::{fig8_paper_reading, Experiment, FIG11_PAPER_WORDS, FIG8_PAPER_WORDS};
use crate::experiments::sweep::{networks_dir, Figure, FinishedRun, Job, SweepArgs};
use crate::flags::TrainArgs;
use crate::flags::ViewerArgs;
use crate::learning::task::train_run;
use crate::recording::record::{Recorder, RecordingInfo, ViewProperties};
use crate::recording::runlog::Entities;
use crate::recording::tables::write_atomic;
use crate::reports::analysis::{confusable_share, overlap_share, protocol_markdown, stray_share, Curves};
use crate::reports::plot::{curves_png, heatmaps_png, CurvePanel, HeatPanel, Series};
use crate::reports::published::at_published_precision;
use crate::rng::{derive_seed, rng_from_seed};

/// A protocol's column names: each message's bits (`000` ... `111`, bit 0
/// first, as the tables' message index) when there are at most 16, else none
/// (the indices).
fn message_ticks(messages: usize) -> Vec<String> {
    if messages > 16 {
        return Vec::new();
    }
    let bits = messages.trailing_zeros() as usize;
    (0..messages)
        .map(|m| crate::communication::message::message_bits(m, bits))
        .collect()
}

/// The name and properties of a figure drawn from another's runs.
fn derived_info(binary: &str, experiment: &str, units: &[UnitKind], source: &Path) -> RecordingInfo {
    let units: Vec<&str> = units.iter().map(|u| u.name()).collect();
    RecordingInfo {
        name: binary.to_string(),
        properties: vec![
            ("binary", binary.to_string()),
            ("experiment", experiment.to_string()),
            ("units", units.join(",")),
            ("source", source.display().to_string()),
        ],
    }
}

/// A figure table's curves and its units (sorted), one unit's rows in
/// memory at a time (a unit's curves depend on its runs only).
fn curves_by_unit(table: &Path) -> Result<(Curves, Vec<UnitKind>)> {
    let (mut curves, mut units) = (Curves::default(), Vec::new());
    crate::recording::tables::for_each_unit(table, |df| {
        for u in crate::recording::tables::strings(&df, "unit")?.iter().take(1) {
            units.push(UnitKind::from_name(u)?);
        }
        curves.extend(Curves::of(&at_published_precision(df)?)?);
        Ok(())
    })?;
    units.sort();
    units.dedup();
    Ok((curves, units))
}

/// Fig. 8 from Fig. 7's table: the amplitude EWMA, mean over seeds per unit, as a
/// recording at `recording` (if any) and `figures_dir/fig8_comm_amplitude.png`.
/// Returns the outcome table (Markdown).
pub fn comm_amplitude(table: &Path, recording: Option<(&ViewerArgs, &Path)>, figures_dir: &Path) -> Result<String> {
    let (curves, units) = curves_by_unit(table)?;
    let mut props = ViewProperties::default();
    let amplitude = props.series(
        TimeSeriesView::new("Communication amplitude (EWMA, alpha = 5e-5), mean over seeds")
            .with_origin("/comm/amplitude_ewma"),
        true,
    );
    let blueprint = props.layout(
        Blueprint::new(Horizontal::new([
            TextDocumentView::new("Notebook").with_origin("/notebook").into(),
            amplitude,
        ]))
        .with_auto_views(false),
    );
    let rec = match recording {
        Some((viewer, p)) => {
            let info = derived_info("fig8_comm_amplitude", "complex_matrix", &units, table);
            Recorder::open(viewer, p, &info, blueprint)?
        }
        None => Recorder::disabled(),
    };
    let mut outcome = String::from("| unit | max (ours) | final (ours) | paper |\n|---|---|---|---|\n");
    let mut series = Vec::new();
    for u in &units {
        let path = Entities::unit_metric("comm_amplitude_ewma", *u);
        rec.series_style(&path, u.label(), u.color(), 2.0)?;
        let mut max = f64::MIN;
        let mut last = f64::NAN;
        let mut points = Vec::new();
        for (it, m, sd) in curves.get(u.name(), "comm_amplitude_ewma") {
            rec.set_iteration(it);
            rec.scalar(&path, m)?;
            max = max.max(m);
            last = m;
            points.push((it as f64, m, sd));
        }
        outcome.push_str(&format!(
            "| {} | {max:.3} | {last:.3} | {} |\n",
            u.label(),
            fig8_paper_reading(*u)
        ));
        series.push(Series {
            label: u.label().into(),
            color: u.color(),
            points,
        });
    }
    curves_png(
        &figures_dir.join("fig8_comm_amplitude.png"),
        "Figure 8: communication amplitude, Complex Matrix game (mean ± std over seeds)",
        &[CurvePanel {
            title: "mean |x| of the C-Net output, EWMA (alpha = 5e-5), log scale".into(),
            x_label: "training iteration".into(),
            y_label: "communication amplitude".into(),
            log_y: true,
            series,
        }],
        1,
    )?;
    let md = format!(
        "# Figure 8: communication amplitude in the Complex Matrix game\n\n\
         **Binary** `fig8_comm_amplitude`, from `{}`.\n\n## The paper's words\n\n*“{FIG8_PAPER_WORDS}”*\n\n\
         ## Outcome\n\nMean over seeds of the per-iteration EWMA (alpha = 5e-5, bias-corrected) \
         of mean |x| during training.\n\n{outcome}",
        table.display()
    );
    rec.markdown(Entities::NOTEBOOK, &md)?;
    rec.finish()?;
    Ok(outcome)
}

/// "before errors" for the messages as sent, "after errors" as received.
fn stage(what: &str) -> &'static str {
    if what == "sent" {
        "before errors"
    } else {
        "after errors"
    }
}

/// What Fig. 11 shows and where its inputs are.
#[derive(Debug, Clone)]
pub struct ProtocolArgs {
    /// Units to show.
    pub units: Vec<UnitKind>,
    /// Which seed's networks (0-based seed index of fig10's sweep).
    pub seed_index: usize,
    /// Evaluation messages to count.
    pub messages: usize,
    /// Base seed (as fig10's) for runs trained here when no saved networks exist.
    pub base_seed: u64,
    /// Folder of results (`<out>/data/networks/...`), `fig11_protocols.md` and `figures/`.
    pub out_dir: PathBuf,
    /// The recording, if any.
    pub recording: Option<PathBuf>,
    /// Rerun's options (a live viewer instead of the file).
    pub viewer: ViewerArgs,
    /// Trainer flags for runs trained here.
    pub train: TrainArgs,
}

/// Fig. 11: each unit's protocol of the error-correction game before and after
/// the channel, from fig10's saved networks (or runs trained here with fig10's
/// seeds); a recording, `fig11_protocols.md` and `figures/fig11_confusion_matrices.png`.
/// Returns the summary table (Markdown).
pub fn confusion_matrices(args: &ProtocolArgs) -> Result<String> {
    if args.messages == 0 {
        return Err(DiscoError::invalid("messages", 0, "must be at least 1"));
    }
    let setup = crate::experiments::registry::ERROR_CORRECTION;
    let episodes = args.messages.div_ceil(setup.agents);
    let rec = fig11_recording(args)?;
    let mut heat = Vec::new();
    let mut md = String::new();
    let mut summary = String::from("| unit | eval return | stray sent messages | overlap after errors | read wrong by a majority decoder | source |\n|---|---|---|---|---|---|\n");
    for &u in &args.units {
        let (trainer, seed, source) = fig10_run(args, u)?;
        let mut rng = rng_from_seed(derive_seed(seed, &["fig11"]));
        let proto = trainer.protocol(episodes, &mut rng)?;
        let (sent, received) = (proto.sent, proto.received);
        let overlap = overlap_share(&received);
        let stray = stray_share(&sent);
        let confusable = confusable_share(&received);
        for (what, m) in [("sent", &sent), ("received", &received)] {
            rec.matrix(
                &Entities::unit_protocol(what, u),
                m.nrows(),
                m.ncols(),
                m.iter().map(|&c| c as f32).collect(),
                ["input number", "message"],
                true,
            )?;
            heat.push(HeatPanel {
                title: format!("{} {}", u.label(), stage(what)),
                values: m.mapv(|c| c as f64),
                x_label: "message (bit 0 first)".into(),
                y_label: "input number".into(),
                x_ticks: message_ticks(m.ncols()),
                y_ticks: Vec::new(),
                max: None,
            });
        }
        summary.push_str(&format!(
            "| {} | {:.3} | {:.2}% | {:.2}% | {:.2}% | {source} |\n",
            u.label(),
            proto.mean_return,
            100.0 * stray,
            100.0 * overlap,
            100.0 * confusable
        ));
        md.push_str(&format!(
            "### {}\n\nBefore errors (as sent):\n\n{}\nAfter errors (as received):\n\n{}\n",
            u.label(),
            protocol_markdown(&sent, setup.bits),
            protocol_markdown(&received, setup.bits)
        ));
    }
    let page = format!(
        "# Figure 11: the protocols of the error-correction game\n\n\
         N = 10, M = 2, 3-bit messages, each copy corrupted with probability 1/2 by one flip. \
         {} sent messages per unit ({} episodes), seed index {}. Rows: input number; columns: \
         message, bit 0 most significant. *Overlap*: the share of received messages that \
         occur for both inputs; *read wrong*: the received messages a majority decoder (each \
         message read as the input that sends it most often) gets wrong.\n\n## The paper's words\n\n*“{FIG11_PAPER_WORDS}”*\n\n## Outcome\n\n{summary}\n{md}",
        episodes * setup.agents,
        episodes,
        args.seed_index
    );
    rec.markdown(Entities::NOTEBOOK, &page)?;
    write_atomic(&args.out_dir.join("fig11_protocols.md"), page.as_bytes())?;
    heatmaps_png(
        &args.out_dir.join("figures").join("fig11_confusion_matrices.png"),
        &format!(
            "Figure 11: protocols of the error-correction game, seed index {} (rows: input, columns: message)",
            args.seed_index
        ),
        &heat,
        2,
    )?;
    rec.finish()?;
    Ok(summary)
}

/// Fig. 11's recording: the notebook beside each unit's protocols.
fn fig11_recording(args: &ProtocolArgs) -> Result<Recorder> {
    let mut views = Vec::new();
    for u in &args.units {
        for what in ["sent", "received"] {
            views.push(
                TensorView::new(format!("{} {}", u.label(), stage(what)))
                    .with_origin(format!("/{}", Entities::unit_protocol(what, *u)))
                    .into(),
            );
        }
    }
    let blueprint = Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        Grid::new(views).with_grid_columns(2).into(),
    ]))
    .with_auto_views(false);
    match &args.recording {
        Some(p) => {
            let source = args.out_dir.join("data");
            let mut info = derived_info("fig11_confusion_matrices", "error_correction", &args.units, &source);
            info.properties.push(("seed_index", args.seed_index.to_string()));
            Recorder::open(&args.viewer, p, &info, blueprint)
        }
        None => Ok(Recorder::disabled()),
    }
}

/// The error-correction run of `unit` at Fig. 11's seed index: the networks
/// fig10 saved, or, when there are none, a run trained here with the seed and
/// config fig10's sweep gives it (the registry's). Returns the trainer, its
/// seed and where it came from.
fn fig10_run(args: &ProtocolArgs, unit: UnitKind) -> Result<(Box<dyn crate::learning::task::Trainer>, u64, String)> {
    let experiment = Experiment::ErrorCorrection;
    let task = experiment.task();
    let seed = experiment.run_seed(args.base_seed, unit, args.seed_index);
    let file =
        networks_dir(&args.out_dir, experiment.entry().binary).join(format!("{unit}-seed{}.json", args.seed_index));
    if file.exists() {
        return Ok((task.load(&file)?, seed, format!("`{}`", file.display())));
    }
    let mut sweep = SweepArgs::defaults(&args.out_dir);
    let fig: Figure = experiment.figure(task, &mut sweep, &args.train)?;
    let iterations = fig.train.iterations;
    println!(
        "{}: no {}, training {iterations} iterations",
        unit.label(),
        file.display()
    );
    let trainer = train_run(&*fig.task, &fig.train, unit, seed, fig.ewma_alpha, |_, _| Ok(()))?.trainer;
    trainer.save(&file)?;
    Ok((trainer, seed, format!("trained here ({iterations} iterations)")))
}

/// A figure's pictures from its whole sweep, in `figures_dir`:
/// `<binary>.png` (evaluation return, mean ± std over seeds per unit),
/// `<binary>_comm.png` (amplitude EWMA and the three communication metrics) and
/// `<binary>_protocols.png` (seed 0's final protocol per unit, as sent and, for
/// a noisy channel, as received). `cells` are the figure's run tables grouped
/// by unit ([`crate::recording::tables::group_by_cell`]); the curves come from
/// them by polars ([`Curves::of_cells`], one unit's runs read at a time).
/// Returns the paths written.
pub fn sweep_figures(
    fig: &Figure,
    runs: &RunSource<'_>,
    cells: &[Vec<PathBuf>],
    figures_dir: &Path,
) -> Result<Vec<PathBuf>> {
    let mut units: Vec<UnitKind> = Vec::new();
    for j in runs.jobs {
        if !units.contains(&j.unit) {
            units.push(j.unit);
        }
    }
    // At the published precision, so that a fresh run and its published set draw the same bytes.
    let curves = Curves::of_cells(cells, at_published_precision)?;
    // Curves are smoothed over about 1% of the evaluations (the raw points are in
    // the recording and the tables).
    let n_points = match runs.jobs.first() {
        Some(j) => (runs.load)(j)?.points.len(),
        None => 0,
    };
    let window = (n_points / 100).max(1);
    let panel = |title: &str, y: &str, log_y: bool, column: &str| {
        curve_panel(&curves, &units, window, (title, y, log_y), column)
    };
    let seeds = runs.jobs.iter().map(|j| j.seed_index).max().map_or(0, |k| k + 1);
    let mut written = Vec::new();
    let path = figures_dir.join(format!("{}.png", fig.binary));
    let whole = panel(
        "evaluation return (greedy, units in evaluation mode)",
        "return",
        false,
        "eval_return",
    );
    let panels: Vec<CurvePanel> = std::iter::once(whole.clone()).chain(zoomed(&whole)).collect();
    curves_png(
        &path,
        &format!("{} (mean ± std over {seeds} seeds)", fig.title),
        &panels,
        1,
    )?;
    written.push(path);
    let path = figures_dir.join(format!("{}_comm.png", fig.binary));
    curves_png(
        &path,
        &format!("{}: communication (mean ± std over {seeds} seeds)", fig.title),
        &[
            panel(
                "amplitude mean |x|, EWMA (log scale)",
                "amplitude",
                true,
                "comm_amplitude_ewma",
            ),
            panel("message entropy H(m)", "bits", false, "message_entropy"),
            panel(
                "speaker consistency I(observation; m)",
                "bits",
                false,
                "speaker_consistency",
            ),
            panel(
                "causal influence of a message on the action",
                "bits",
                false,
                "causal_influence",
            ),
        ],
        2,
    )?;
    written.push(path);
    written.push(mechanism_figure(fig, &units, window, seeds, cells, figures_dir)?);
    if let Some(path) = protocol_figure(fig, runs, figures_dir)? {
        written.push(path);
    }
    Ok(written)
}

/// `<binary>_mechanism.png`: the greedy return with the units in training
/// mode beside the evaluation-mode one, and, where the task has them, the
/// gradient diagnostics (cosine; bias and variance as log10, clipped to
/// +-[`crate::communication::diagnostics::LOG_RATIO_CLIP`], so the mean over seeds is a geometric one that a
/// vanishing ||g|| does not rule; the exact norm beside them).
fn mechanism_figure(
    fig: &Figure,
    units: &[UnitKind],
    window: usize,
    seeds: usize,
    cells: &[Vec<PathBuf>],
    figures_dir: &Path,
) -> Result<PathBuf> {
    let curves = Curves::of_cells(cells, |df| {
        let mut df = at_published_precision(df)?;
        for c in ["grad_bias", "grad_variance"] {
            let logged = df
                .column(c)
                .tabled()?
                .cast(&polars::prelude::DataType::Float64)
                .tabled()?
                .f64()
                .tabled()?
                .apply_values(log10_ratio)
                .with_name(c.into());
            df.with_column(polars::prelude::IntoColumn::into_column(logged))
                .tabled()?;
        }
        Ok(df)
    })?;
    let panel = |title: &str, y: &str, column: &str| curve_panel(&curves, units, window, (title, y, false), column);
    let mut panels = vec![
        panel("return, units in evaluation mode", "return", "eval_return"),
        panel("return, units in training mode", "return", "eval_train_mode_return"),
    ];
    let has_gradients = units
        .iter()
        .any(|u| curves.get(u.name(), "grad_cosine").iter().any(|p| p.1.is_finite()));
    if has_gradients {
        panels.extend([
            panel("cosine(mean estimate, exact)", "cosine", "grad_cosine"),
            panel(
                "bias, log10, clipped at ±6",
                "log10 ||E g_est - g|| / ||g||",
                "grad_bias",
            ),
            panel(
                "variance, log10, clipped at ±6 (STE: 0)",
                "log10 tr Cov(g_est) / ||g||^2",
                "grad_variance",
            ),
            panel("exact gradient norm per sender", "||g||", "grad_norm"),
        ]);
    }
    let path = figures_dir.join(format!("{}_mechanism.png", fig.binary));
    curves_png(
        &path,
        &format!(
            "{}: train/eval gap{} (mean ± std over {seeds} seeds)",
            fig.title,
            if has_gradients { " and gradient vs exact" } else { "" }
        ),
        &panels,
        2,
    )?;
    Ok(path)
}

/// A sweep's finished runs as the figures read them: their jobs in order,
/// each run read back from its record on disk when it is needed (one at a
/// time: a sweep's memory does not grow with its seeds).
pub struct RunSource<'a> {
    /// The runs' jobs, in job order.
    pub jobs: &'a [Job],
    /// Reads one run back from its record.
    pub load: &'a dyn Fn(&Job) -> Result<FinishedRun>,
}

/// Seed 0's final protocols, one heat map per unit (and per stage on a noisy channel).
fn protocol_figure(fig: &Figure, runs: &RunSource<'_>, figures_dir: &Path) -> Result<Option<PathBuf>> {
    let noisy = fig.task.noisy_channel();
    let [rows_label, _] = fig.task.protocol_axes();
    let mut heat = Vec::new();
    for j in runs.jobs.iter().filter(|j| j.seed_index == 0) {
        let r = (runs.load)(j)?;
        let mut both = vec![("sent", &r.sent_codes)];
        if noisy {
            both.push(("received", &r.received_codes));
        }
        for (what, m) in both {
            heat.push(HeatPanel {
                title: format!("{} ({what})", r.job.unit.label()),
                values: m.mapv(|c| c as f64),
                x_label: if m.ncols() <= 16 {
                    "message (bit 0 first)".into()
                } else {
                    format!("message (index 0..{})", m.ncols().saturating_sub(1))
                },
                y_label: rows_label.into(),
                x_ticks: message_ticks(m.ncols()),
                y_ticks: Vec::new(),
                max: None,
            });
        }
    }
    if heat.is_empty() {
        return Ok(None);
    }
    let path = figures_dir.join(format!("{}_protocols.png", fig.binary));
    let cols = if noisy { 2 } else { 4 };
    heatmaps_png(&path, &format!("{}: final protocols of seed 0", fig.title), &heat, cols)?;
    Ok(Some(path))
}

/// When the untrained start stretches a panel's y axis (its whole range more
/// than 3 times that of the curves after the first 10% of training, as
/// Fig. 9's -400 start flattens the -40 to -15 where the units differ), the
/// same curves from 10% of training on, on an axis fitted to them.
fn zoomed(whole: &CurvePanel) -> Option<CurvePanel> {
    let last = whole
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(0.0f64, f64::max);
    let from = last / 10.0;
    let span = |keep: &dyn Fn(f64) -> bool| {
        let (lo, hi) = whole
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| keep(p.0) && p.1.is_finite())
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                (lo.min(p.1 - p.2), hi.max(p.1 + p.2))
            });
        hi - lo
    };
    let (all, late) = (span(&|_| true), span(&|x| x >= from));
    if !(late > 0.0 && all > 3.0 * late) {
        return None;
    }
    let mut z = whole.clone();
    z.title = format!(
        "the same from iteration {} on (10% of training), y axis fitted to it",
        crate::reports::plot::thousands(from)
    );
    for s in &mut z.series {
        s.points.retain(|p| p.0 >= from);
    }
    Some(z)
}

/// One panel of per-unit curves of `column` (mean ± std over seeds), smoothed
/// over `window` evaluations; `(title, y label, log scale)`.
fn curve_panel(
    curves: &Curves,
    units: &[UnitKind],
    window: usize,
    (title, y, log_y): (&str, &str, bool),
    column: &str,
) -> CurvePanel {
    CurvePanel {
        title: if window > 1 {
            format!("{title} (moving average over {window} evaluations)")
        } else {
            title.into()
        },
        x_label: "training iteration".into(),
        y_label: y.into(),
        log_y,
        series: units
            .iter()
            .map(|&u| {
                let raw: Vec<(f64, f64, f64)> = curves
                    .get(u.name(), column)
                    .into_iter()
                    .map(|(it, m, sd)| (it as f64, m, sd))
                    .collect();
                Series {
                    label: u.label().into(),
                    color: u.color(),
                    points: crate::reports::plot::smooth(&raw, window),
                }
            })
            .collect(),
    }
}

/// The Switch Riddle's learned protocols as Markdown, written to `path`: per
/// run its final score (Table 4's per-seed score, from the sweep's
/// `summary`) and (n = 3) its agreement with the paper's protocol, then each
/// unit's seed-0 decision table beside the paper's.
pub fn switch_protocols(
    fig: &Figure,
    setup: &crate::learning::dial::SwitchSetup,
    (runs, summary): (&[FinishedRun], &[crate::reports::analysis::Table4Row]),
    path: &Path,
) -> Result<String> {
    use crate::learning::dial::{agreement, decisions};
    let paper =
        (setup.agents == 3).then_some(crate::environments::paper_protocol_n3 as crate::environments::ScriptedPolicy);
    let mut md = format!(
        "# {}: learned protocols\n\nThe room agent's decisions over {} greedy episodes per run (units in evaluation mode): per situation (day, first visit or again, the incoming bit), how often it told and how often it sent 1. {}\n\n| unit | seed | final score | action agreement | message agreement | bit |\n|---|---|---|---|---|---|\n",
        fig.title,
        fig.protocol_episodes,
        if paper.is_some() {
            "Agreement is with the paper's n = 3 protocol, weighted by how often each situation occurs, under the better reading of the bit (\"inverted\": the run's 1 means the paper's 0)."
        } else {
            "The paper gives a protocol for n = 3 only, so there is nothing to agree with here."
        }
    );
    for r in runs {
        let d = decisions(&r.sent_codes);
        let (act, msg, bit) = match paper {
            Some(p) => {
                let a = agreement(&d, p);
                (
                    format!("{:.3}", a.action),
                    format!("{:.3}", a.message),
                    if a.inverted { "inverted" } else { "as the paper's" },
                )
            }
            None => ("–".into(), "–".into(), "–"),
        };
        let score = summary
            .iter()
            .find(|row| row.unit == r.job.unit.name())
            .and_then(|row| row.scores.get(r.job.seed_index))
            .map_or("–".into(), |s| format!("{s:.3}"));
        md.push_str(&format!(
            "| {} | {} | {score} | {act} | {msg} | {bit} |\n",
            r.job.unit.label(),
            r.job.seed_index,
        ));
    }
    for r in runs.iter().filter(|r| r.job.seed_index == 0) {
        md.push_str(&format!("\n## {} (seed 0)\n\n| day | visit | incoming | seen | Tell | sent 1 | decision |{}\n|---|---|---|---|---|---|---|{}\n", r.job.unit.label(), if paper.is_some() { " paper |" } else { "" }, if paper.is_some() { "---|" } else { "" }));
        for d in decisions(&r.sent_codes) {
            let show = |a: crate::environments::SwitchAction, m: bool| format!("{a:?}, send {}", u8::from(m));
            let incoming = ["none", "0", "1"][d.incoming];
            let visit = if d.again { "again" } else { "first" };
            let mut line = format!(
                "| {} | {visit} | {incoming} | {} | {:.2} | {:.2} | {} |",
                d.day + 1,
                d.count,
                d.tell,
                d.on,
                show(d.action(), d.message())
            );
            if let Some(p) = paper {
                let (a, m) = p(d.day, d.again, d.incoming_bit());
                line.push_str(&format!(" {} |", show(a, m)));
            }
            md.push_str(&line);
            md.push('\n');
        }
    }
    write_atomic(path, md.as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reports::plot::Series;

    fn panel(points: Vec<(f64, f64, f64)>) -> CurvePanel {
        CurvePanel {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![Series {
                label: "a".into(),
                color: [0, 0, 0],
                points,
            }],
        }
    }

    #[test]
    fn an_untrained_start_that_stretches_the_axis_gets_a_zoomed_panel() {
        // Fig. 9's shape: -400 at the start, then between -40 and -15.
        let pts: Vec<_> = (0..=200)
            .map(|i| {
                let x = f64::from(i) * 100.0;
                (
                    x,
                    if x < 1500.0 {
                        -400.0
                    } else {
                        -40.0 + 25.0 * x / 20_000.0
                    },
                    2.0,
                )
            })
            .collect();
        let z = zoomed(&panel(pts)).expect("a zoomed panel");
        assert!(z.series[0].points.iter().all(|p| p.0 >= 2000.0));
        assert_eq!(z.series[0].points.len(), 181);
        assert!(z.title.contains("2k"), "{}", z.title);
        // A curve that spans its axis evenly gets none.
        let even: Vec<_> = (0..=100).map(|i| (f64::from(i), f64::from(i), 0.0)).collect();
        assert!(zoomed(&panel(even)).is_none());
    }

    #[test]
    fn message_ticks_are_bit_strings_with_bit_0_first() {
        let t = message_ticks(8);
        assert_eq!(t, ["000", "001", "010", "011", "100", "101", "110", "111"]);
        // The tables' message index reads bit 0 as the most significant.
        assert_eq!(crate::communication::message::message_index(&[1.0, 0.0, 0.0]), 4);
        assert_eq!(message_ticks(4), ["00", "01", "10", "11"]);
        assert!(message_ticks(256).is_empty());
    }
}
