//! Figures that are made from other figures' results: Fig. 8 (the amplitude
//! columns of Fig. 7's table) and Fig. 11 (the networks Fig. 10 saved). Their
//! binaries and `reproduce` call these.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use rerun::blueprint::{Blueprint, Grid, Horizontal, TensorView, TextDocumentView, TimeSeriesView};

use crate::analysis::{confusable_share, overlap_share, protocol_markdown, read_table, stray_share, write_atomic};
use crate::config::{TrainArgs, TrainConfig};
use crate::dial::{run_matrix, MatrixTrainer};
use crate::discretize::UnitKind;
use crate::error::{DiscoError, Result};
use crate::experiment::networks_dir;
use crate::plot::{curves_png, heatmaps_png, CurvePanel, HeatPanel, Series};
use crate::presets::MatrixPreset;
use crate::record::Recorder;
use crate::rng::{derive_seed, rng_from_seed};

/// The paper's description of Figure 8.
pub const FIG8_PAPER_WORDS: &str = "This figure shows the evolution of the communication amplitude through training. We see that the curve of the Straight Through Estimator rises slowly throughout training, reaching a maximum value of around 0.4. The curves of the other methods starts rising quickly at around 15k training iterations. The Discretize Regularize Unit and the Gumbel Softmax reach a maximum value of around 1.8. The Discretize Regularize Unit adapted with a Straight Through Estimator and the Gumbel Softmax Straight Through Estimator reach a maximum value of around 2.1.";

/// The paper's reading of each unit's amplitude (claim 4).
pub fn fig8_paper_reading(u: UnitKind) -> &'static str {
    match u {
        UnitKind::Ste => "below 0.5 (max about 0.4)",
        UnitKind::Dru | UnitKind::Gs => "approaches 1.8",
        UnitKind::StDru | UnitKind::StGs => "exceeds 2.0 (about 2.1)",
        UnitKind::NoComm | UnitKind::Continuous => "– (baseline, not in the paper)",
    }
}

/// Fig. 8 from Fig. 7's table: the amplitude EWMA, mean over seeds per unit, as a
/// recording at `recording` (if any) and `figures_dir/fig8_comm_amplitude.png`.
/// Returns the outcome table (Markdown).
pub fn comm_amplitude(table: &Path, recording: Option<&Path>, figures_dir: &Path) -> Result<String> {
    // Read the amplitude column: unit -> iteration -> values over seeds.
    let df = read_table(table)?;
    let malformed = |why: String| DiscoError::Malformed {
        path: table.to_path_buf(),
        why,
    };
    let units = df.column("unit")?.str()?.clone();
    let its = df.column("iteration")?.cast(&DataType::UInt64)?;
    let its = its.u64()?;
    let amp = df
        .column("comm_amplitude_ewma")
        .map_err(|_| malformed("no comm_amplitude_ewma column".into()))?
        .cast(&DataType::Float64)?;
    let amp = amp.f64()?;
    let mut curves: BTreeMap<UnitKind, BTreeMap<u64, Vec<f64>>> = BTreeMap::new();
    for i in 0..df.height() {
        let (Some(u), Some(it), Some(a)) = (units.get(i), its.get(i), amp.get(i)) else {
            return Err(malformed(format!("empty cell in row {i}")));
        };
        let u = UnitKind::from_name(u)?;
        curves.entry(u).or_default().entry(it).or_default().push(a);
    }

    let blueprint = Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        TimeSeriesView::new("Communication amplitude (EWMA, alpha = 5e-5), mean over seeds")
            .with_origin("/comm/amplitude_ewma")
            .into(),
    ]))
    .with_auto_views(false);
    let rec = match recording {
        Some(p) => Recorder::create("fig8_comm_amplitude", p, blueprint)?,
        None => Recorder::disabled(),
    };
    let mut outcome = String::from("| unit | max (ours) | final (ours) | paper |\n|---|---|---|---|\n");
    let mut series = Vec::new();
    for (u, by_it) in &curves {
        rec.series_style(&format!("comm/amplitude_ewma/{u}"), u.label(), u.color(), 2.0)?;
        let mut max = f64::MIN;
        let mut last = f64::NAN;
        let mut points = Vec::new();
        for (&it, vals) in by_it {
            let (m, sd) = crate::experiment::mean_std(vals);
            rec.set_iteration(it as usize);
            rec.scalar(&format!("comm/amplitude_ewma/{u}"), m)?;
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
    rec.markdown("notebook", &md)?;
    rec.finish()?;
    Ok(outcome)
}

/// The paper's description of Figure 11.
pub const FIG11_PAPER_WORDS: &str = "This figure shows the communication protocol for each of the discretization methods before and after errors are introduced. For the Straight Through Estimator we see that for both possible input numbers the same message is generated. The Gumbel Softmax and the Straight Through Gumbel Softmax show a communication protocol where in almost all cases the same input is mapped on the same message. For the Gumbel Softmax 1% of the inputs are mapped on different output messages. This causes an overlap between the messages for both input numbers after introducing errors in 0.5% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. For the Straight Through Gumbel Softmax 0.5% of the input numbers are mapped onto different numbers. This causes an overlap between the messages for both input numbers after introducing errors in 0.3% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. The Discretize Regularize Unit and the Discretize Regularize Unit adapted with a Straight Through Estimator produce an communication protocol that always maps the same input number on the same message. After introducing errors, we see that the output messages do not show any overlap between the two possible input messages.";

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
    /// Trainer flags for runs trained here.
    pub train: TrainArgs,
}

/// Fig. 11: each unit's protocol of the error-correction game before and after
/// the channel, from fig10's saved networks (or runs trained here with fig10's
/// seeds); a recording, `fig11_protocols.md` and `figures/fig11_confusion_matrices.png`.
/// Returns the summary table (Markdown).
pub fn confusion_matrices(args: &ProtocolArgs) -> Result<String> {
    let preset = MatrixPreset::error_correction();
    if args.messages == 0 {
        return Err(DiscoError::invalid("messages", 0, "must be at least 1"));
    }
    let episodes = args.messages.div_ceil(preset.setup.agents);
    let nets = networks_dir(&args.out_dir, preset.binary);

    let mut views = Vec::new();
    for u in &args.units {
        for what in ["sent", "received"] {
            views.push(
                TensorView::new(format!("{} {}", u.label(), stage(what)))
                    .with_origin(format!("/protocol/{what}/{u}"))
                    .into(),
            );
        }
    }
    let blueprint = Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        Grid::new(views).with_grid_columns(2).into(),
    ]))
    .with_auto_views(false);
    let rec = match &args.recording {
        Some(p) => Recorder::create("fig11_confusion_matrices", p, blueprint)?,
        None => Recorder::disabled(),
    };
    let mut heat = Vec::new();

    let mut md = String::new();
    let mut summary = String::from("| unit | eval return | stray sent messages | overlap after errors | read wrong by a majority decoder | source |\n|---|---|---|---|---|---|\n");
    for &u in &args.units {
        // Networks: fig10's saved run, or a run trained here with fig10's seed.
        let file = nets.join(format!("{u}-seed{}.json", args.seed_index));
        let seed = derive_seed(
            args.base_seed,
            &[preset.experiment, u.name(), &args.seed_index.to_string()],
        );
        let (trainer, source) = if file.exists() {
            (MatrixTrainer::load(&file)?, format!("`{}`", file.display()))
        } else {
            let mut train = TrainConfig {
                iterations: preset.iterations,
                ..TrainConfig::default()
            };
            args.train.apply(&mut train);
            println!(
                "{}: no {}, training {} iterations",
                u.label(),
                file.display(),
                train.iterations
            );
            let out = run_matrix(&preset.setup, &train, u, seed, 5e-5, |_, _| {})?;
            out.trainer.save(seed, &file)?;
            (out.trainer, format!("trained here ({} iterations)", train.iterations))
        };
        let bits = trainer.setup().bits;
        let mut rng = rng_from_seed(derive_seed(seed, &["fig11"]));
        let ev = trainer.evaluate(episodes, &mut rng, 0, true);
        let sent = ev.sent_codes.expect("asked for codes");
        let received = ev.received_codes.expect("asked for codes");
        let overlap = overlap_share(&received);
        let stray = stray_share(&sent);
        let confusable = confusable_share(&received);
        for (what, m) in [("sent", &sent), ("received", &received)] {
            rec.matrix(
                &format!("protocol/{what}/{u}"),
                m.nrows(),
                m.ncols(),
                m.iter().map(|&c| c as f32).collect(),
                ["input number", "message"],
                true,
            )?;
            heat.push(HeatPanel {
                title: format!("{} {}", u.label(), stage(what)),
                values: m.mapv(|c| c as f64),
                x_label: format!("message (0..{}, bit 0 most significant)", m.ncols() - 1),
                y_label: "input number".into(),
            });
        }
        summary.push_str(&format!(
            "| {} | {:.3} | {:.2}% | {:.2}% | {:.2}% | {source} |\n",
            u.label(),
            ev.mean_return,
            100.0 * stray,
            100.0 * overlap,
            100.0 * confusable
        ));
        md.push_str(&format!(
            "### {}\n\nBefore errors (as sent):\n\n{}\nAfter errors (as received):\n\n{}\n",
            u.label(),
            protocol_markdown(&sent, bits),
            protocol_markdown(&received, bits)
        ));
    }
    let page = format!(
        "# Figure 11: the protocols of the error-correction game\n\n\
         N = 10, M = 2, 3-bit messages, each copy corrupted with probability 1/2 by one flip. \
         {} sent messages per unit ({} episodes), seed index {}. Rows: input number; columns: \
         message, bit 0 most significant. *Overlap*: the share of received messages that \
         occur for both inputs; *read wrong*: the received messages a majority decoder (each \
         message read as the input that sends it most often) gets wrong.\n\n## The paper's words\n\n*“{FIG11_PAPER_WORDS}”*\n\n## Outcome\n\n{summary}\n{md}",
        episodes * preset.setup.agents,
        episodes,
        args.seed_index
    );
    rec.markdown("notebook", &page)?;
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
