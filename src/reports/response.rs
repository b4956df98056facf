//! Response histograms of a discretization unit (paper Figs. 2-5): the unit's
//! output for many draws at a fixed input, in training and evaluation mode.

use ndarray::Array2;
use rerun::blueprint::{BarChartView, Blueprint, Grid, Horizontal, TextDocumentView, Vertical};
use serde::Serialize;

use crate::communication::units::{UnitKind, UnitParams};
use crate::error::{DiscoError, Result};
pub use crate::experiments::registry::ResponseFigure;
use crate::flags::ViewerArgs;
use crate::recording::record::{Recorder, RecordingInfo};
use crate::rng::{derive_seed, rng_from_seed};

/// The paper's inputs: +-0.1 and +-2.0.
pub const MAGNITUDES: [f32; 2] = [0.1, 2.0];

/// Histogram bins on [0, 1] (matplotlib's default of 10).
pub const BINS: usize = 10;

/// One histogram: the fraction of outputs in each of [`BINS`] equal bins of [0, 1]
/// (1.0 falls in the last bin).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    /// "train" or "eval".
    pub mode: &'static str,
    /// The input value.
    pub x: f32,
    /// Fraction per bin.
    pub fractions: Vec<f64>,
}

/// Fractions of `values` (all in [0, 1]) per bin.
pub fn fractions(values: &[f32], bins: usize) -> Vec<f64> {
    let mut c = vec![0usize; bins];
    for &v in values {
        let b = ((f64::from(v) * bins as f64) as usize).min(bins - 1);
        c[b] += 1;
    }
    c.into_iter().map(|n| n as f64 / values.len() as f64).collect()
}

/// Draws `draws` outputs of `unit` at input `x`.
pub fn responses(unit: UnitKind, params: UnitParams, x: f32, train: bool, draws: usize, seed: u64) -> Result<Vec<f32>> {
    let u = unit.build(params)?;
    let mut rng = rng_from_seed(seed);
    let xs = Array2::from_elem((draws, 1), x);
    let m = if train {
        u.forward_train(xs.view(), &mut rng).0
    } else {
        u.forward_eval(xs.view(), &mut rng)
    };
    Ok(m.into_raw_vec_and_offset().0)
}

/// All eight histograms of a figure: {train, eval} x {+-0.1, +-2.0}.
pub fn histograms(unit: UnitKind, params: UnitParams, draws: usize, base_seed: u64) -> Result<Vec<Histogram>> {
    if draws == 0 {
        return Err(DiscoError::invalid("draws", 0, "must be at least 1"));
    }
    let mut out = Vec::new();
    for (mode, train) in [("train", true), ("eval", false)] {
        for mag in MAGNITUDES {
            for x in [mag, -mag] {
                let seed = derive_seed(base_seed, &["response", unit.name(), mode, &x.to_string()]);
                let v = responses(unit, params, x, train, draws, seed)?;
                out.push(Histogram {
                    mode,
                    x,
                    fractions: fractions(&v, BINS),
                });
            }
        }
    }
    Ok(out)
}

/// The entity path of a histogram.
pub fn hist_path(h: &Histogram) -> String {
    let sign = if h.x > 0.0 { "positive" } else { "negative" };
    crate::recording::runlog::Entities::histogram(h.mode, h.x.abs(), sign)
}

/// A plain-text table of the histograms: one line per histogram, one column per bin.
pub fn table(hists: &[Histogram]) -> String {
    let mut s = format!("{:<6} {:>6} ", "mode", "x");
    for b in 0..BINS {
        s.push_str(&format!(" {:>5}", format!("{:.2}", (b as f64 + 0.5) / BINS as f64)));
    }
    s.push('\n');
    for h in hists {
        s.push_str(&format!("{:<6} {:>6} ", h.mode, format!("{:+.1}", h.x)));
        for f in &h.fractions {
            s.push_str(&format!(" {:>5.3}", f));
        }
        s.push('\n');
    }
    s
}

/// The same table in Markdown.
pub fn markdown_table(hists: &[Histogram]) -> String {
    let mut s = String::from("| mode | x |");
    for b in 0..BINS {
        s.push_str(&format!(
            " {:.2}-{:.2} |",
            b as f64 / BINS as f64,
            (b + 1) as f64 / BINS as f64
        ));
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(BINS));
    s.push('\n');
    for h in hists {
        s.push_str(&format!("| {} | {:+.1} |", h.mode, h.x));
        for f in &h.fractions {
            s.push_str(&format!(" {f:.3} |"));
        }
        s.push('\n');
    }
    s
}

/// Lays out the recording: the notebook page beside a 2 x 2 grid of histograms.
pub fn blueprint() -> Blueprint {
    let mut views = Vec::new();
    for mag in MAGNITUDES {
        for mode in ["train", "eval"] {
            views.push(
                BarChartView::new(format!("{mode} mode, x = ±{mag}"))
                    .with_origin(crate::recording::runlog::Entities::histogram_root(mode, mag))
                    .into(),
            );
        }
    }
    Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        Vertical::new([Grid::new(views).with_grid_columns(2).into()]).into(),
    ]))
    .with_auto_views(false)
}

/// Logs the histograms (positive input in the unit's colour, negative in grey).
pub fn log(rec: &Recorder, unit: UnitKind, hists: &[Histogram]) -> Result<()> {
    let centres: Vec<f64> = (0..BINS).map(|b| (b as f64 + 0.5) / BINS as f64).collect();
    for h in hists {
        let color = if h.x > 0.0 { unit.color() } else { [140, 140, 140] };
        let pct: Vec<f64> = h.fractions.iter().map(|f| 100.0 * f).collect();
        rec.bar_chart(&hist_path(h), &pct, &centres, 1.0 / BINS as f32, color, true)?;
    }
    Ok(())
}

/// The flags of a response-histogram binary.
#[derive(Debug, Clone, clap::Args)]
pub struct ResponseArgs {
    /// Draws per input value (the paper: 10,000)
    #[arg(long, default_value_t = 10_000)]
    pub draws: usize,
    /// Standard deviation of the DRU / ST-DRU noise
    #[arg(long, default_value_t = 2.0)]
    pub sigma: f32,
    /// Gumbel-Softmax temperature (the paper's Fig. 3: 1.0)
    #[arg(long, default_value_t = 1.0)]
    pub tau: f32,
    /// Base seed of the draws
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where to write the recording [default: recordings/<binary>.rrd]
    #[arg(long)]
    pub recording: Option<std::path::PathBuf>,
    /// Folder for the Markdown table (`<out>/<binary>.md`)
    #[arg(long, default_value = "analysis")]
    pub out_dir: std::path::PathBuf,
    /// Rerun's own options: send the histograms to a viewer instead of a file
    #[command(flatten)]
    pub viewer: ViewerArgs,
}

impl ResponseArgs {
    /// The flags' defaults (as `--help` gives them).
    pub fn defaults() -> Self {
        Self {
            draws: 10_000,
            sigma: 2.0,
            tau: 1.0,
            seed: 0,
            recording: None,
            out_dir: "analysis".into(),
            viewer: ViewerArgs::default(),
        }
    }
}

/// A response figure's recording name and properties.
fn recording_info(fig: &ResponseFigure, args: &ResponseArgs) -> RecordingInfo {
    RecordingInfo {
        name: fig.binary.to_string(),
        properties: vec![
            ("binary", fig.binary.to_string()),
            ("unit", fig.unit.name().to_string()),
            ("draws", args.draws.to_string()),
            ("sigma", args.sigma.to_string()),
            ("tau", args.tau.to_string()),
            ("seed", args.seed.to_string()),
        ],
    }
}

/// Draws, prints, records and writes one response figure; returns the histograms.
pub fn run_figure(fig: &ResponseFigure, args: &ResponseArgs) -> Result<Vec<Histogram>> {
    let params = UnitParams {
        sigma: args.sigma,
        tau: args.tau,
        ..UnitParams::default()
    };
    params.check()?;
    let hists = histograms(fig.unit, params, args.draws, args.seed)?;
    let path = args
        .viewer
        .file(args.recording.as_deref())?
        .unwrap_or_else(|| crate::recording::record::default_path(fig.binary));
    let rec = Recorder::open(&args.viewer, &path, &recording_info(fig, args), blueprint())?;
    log(&rec, fig.unit, &hists)?;
    let words = if fig.paper_words.is_empty() {
        "The paper describes this unit but does not plot it.".to_string()
    } else {
        format!("*“{}”*", fig.paper_words)
    };
    let md = format!(
        "# {}\n\n**Binary** `{}` · unit **{}** · {} draws per input · sigma = {}, tau = {} · seed {}\n\n\
         ## The paper's words\n\n{words}\n\n## Outcome: fraction of outputs per bin of [0, 1]\n\n{}\n\n\
         Bars show percentages; positive inputs in colour, negative in grey. Bins are {} equal \
         intervals of [0, 1] (an output of exactly 1 counts in the last).\n",
        fig.title,
        fig.binary,
        fig.unit.label(),
        args.draws,
        args.sigma,
        args.tau,
        args.seed,
        markdown_table(&hists),
        BINS
    );
    rec.markdown("notebook", &md)?;
    let out = args.out_dir.join(format!("{}.md", fig.binary));
    crate::recording::tables::write_atomic(&out, md.as_bytes())?;
    let png = args.out_dir.join("figures").join(format!("{}.png", fig.binary));
    // The paper's layout: training mode left, evaluation right; |x| = 0.1 above,
    // 2.0 below; the positive input in the unit's colour over the negative in grey.
    let mut panels = Vec::new();
    for mag in MAGNITUDES {
        for mode in ["train", "eval"] {
            let pick = |x: f32| hists.iter().find(|h| h.mode == mode && h.x == x);
            let (Some(pos), Some(neg)) = (pick(mag), pick(-mag)) else {
                continue;
            };
            panels.push(crate::reports::plot::BarPanel {
                title: format!("{mode} mode, input x = ±{mag}"),
                bars: vec![
                    (format!("x = -{mag}"), [120, 120, 120], neg.fractions.clone()),
                    (format!("x = +{mag}"), fig.unit.color(), pos.fractions.clone()),
                ],
                range: (0.0, 1.0),
                x_label: "unit output".into(),
            });
        }
    }
    crate::reports::plot::bars_png(
        &png,
        &format!("{}: {} outputs per bin", fig.title, fig.unit.label()),
        &panels,
        2,
    )?;
    print!("{}", table(&hists));
    println!("figure: {}", png.display());
    if let Some(p) = rec.finish()? {
        println!("recording: {}", p.display());
    }
    println!("table: {}", out.display());
    Ok(hists)
}
