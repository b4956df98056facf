//! PNG figures with plotters (pure Rust: bitmap backend, text by ab_glyph with an
//! embedded DejaVu Sans, PNG encoding by the `png` crate), written atomically to
//! `analysis/figures/`. Three kinds, one per kind of paper figure:
//! - [`curves_png`]: curves over iterations, mean over seeds with a shaded
//!   mean ± std band (Figs. 6-10 and the communication metrics);
//! - [`bars_png`]: histograms (Figs. 2-5);
//! - [`heatmaps_png`]: count matrices (Fig. 11).
//!
//! The pictures are deterministic: the same data give the same bytes.

use std::path::Path;
use std::sync::Once;

use ndarray::Array2;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{DiscoError, Result};

/// Pixels per panel.
const PANEL: (u32, u32) = (640, 420);
/// Narrowest figure (room for the title of a one-panel figure).
const MIN_WIDTH: u32 = 900;
/// Height of the figure's title strip.
const TITLE_H: u32 = 36;
const FONT: &str = "sans-serif";

fn plot_err(e: impl std::fmt::Display) -> DiscoError {
    DiscoError::Plot(e.to_string())
}

fn register_font() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| DiscoError::Plot("the embedded DejaVu Sans font does not load".into()));
    });
    result
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// One curve: (x, mean, std) per point; the band is mean ± std (std 0: no band).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Line and band colour.
    pub color: [u8; 3],
    /// (x, mean, std) in x order.
    pub points: Vec<(f64, f64, f64)>,
}

/// One panel of curves.
#[derive(Debug, Clone)]
pub struct CurvePanel {
    /// Panel caption.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// A logarithmic y axis (for quantities that grow by orders of magnitude).
    pub log_y: bool,
    /// The curves.
    pub series: Vec<Series>,
}

/// One histogram panel: one or more histograms over the same equal bins of
/// `range`, overlaid with transparency (as the paper's Figs. 2-5 overlay the
/// positive and the negative input).
#[derive(Debug, Clone)]
pub struct BarPanel {
    /// Panel caption.
    pub title: String,
    /// (legend label, colour, bar heights (fractions), one per bin).
    pub bars: Vec<(String, [u8; 3], Vec<f64>)>,
    /// The bins' span.
    pub range: (f64, f64),
    /// x-axis label.
    pub x_label: String,
}

/// One heat-map panel: rows top to bottom.
#[derive(Debug, Clone)]
pub struct HeatPanel {
    /// Panel caption.
    pub title: String,
    /// The values (drawn on a white-to-blue scale from 0 to the panel's maximum).
    pub values: Array2<f64>,
    /// x-axis label (columns).
    pub x_label: String,
    /// y-axis label (rows).
    pub y_label: String,
    /// Column names, written under the cells' centres (empty: 0, 1, ...).
    pub x_ticks: Vec<String>,
    /// Row names, beside the cells' centres (empty: 0, 1, ...).
    pub y_ticks: Vec<String>,
    /// The value drawn darkest (None: the panel's maximum; a share: 1).
    pub max: Option<f64>,
}

/// The name of cell `i` on an axis: `ticks[i]`, or `i` when there are none.
fn tick(ticks: &[String], i: usize) -> String {
    ticks.get(i).cloned().unwrap_or_else(|| i.to_string())
}

/// The last value of a segmented axis of `n` cells (plotters' integer ranges
/// include their end: `0..n - 1` makes `n` segments).
fn last(n: usize) -> u32 {
    n.saturating_sub(1) as u32
}

/// Most tick labels per heat-map axis (a 256-column protocol gets every 32nd).
const MAX_TICKS: usize = 16;

/// Draws `panels` on a grid of `cols` columns under a title and writes the PNG.
fn figure<T>(
    path: &Path,
    title: &str,
    panels: &[T],
    cols: usize,
    draw: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>, &T) -> Result<()>,
) -> Result<()> {
    if panels.is_empty() {
        return Err(DiscoError::Plot(format!("no panels to draw for `{}`", path.display())));
    }
    register_font()?;
    let cols = cols.clamp(1, panels.len());
    let rows = panels.len().div_ceil(cols);
    let (w, h) = ((PANEL.0 * cols as u32).max(MIN_WIDTH), PANEL.1 * rows as u32 + TITLE_H);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, body) = root.split_vertically(TITLE_H);
        top.titled(title, (FONT, 22).into_font().color(&BLACK))
            .map_err(plot_err)?;
        let areas = body.split_evenly((rows, cols));
        for (area, panel) in areas.iter().zip(panels) {
            draw(area, panel)?;
        }
        root.present().map_err(plot_err)?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(plot_err)?;
        writer.write_image_data(&buf).map_err(plot_err)?;
        writer.finish().map_err(plot_err)?;
    }
    crate::recording::tables::write_atomic(path, &png_bytes)
}

/// A panel's chart: caption, margin and label areas, the same in every figure.
fn panel_builder<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.caption(title, (FONT, 17))
        .margin(10)
        .x_label_area_size(38)
        .y_label_area_size(56);
    b
}

/// A y range with 5% margins; (0, 1) when there is nothing finite to show
/// (a panel of NaN only leaves `lo > hi`, and plotters would search for ticks
/// on a range of 1e308 forever).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Curves (mean over seeds with a shaded mean ± std band), one panel per [`CurvePanel`].
pub fn curves_png(path: &Path, title: &str, panels: &[CurvePanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, m, sd) in p.series.iter().flat_map(|s| s.points.iter()) {
            if m.is_finite() {
                (x0, x1) = (x0.min(x), x1.max(x));
                (y0, y1) = (y0.min(m - sd), y1.max(m + sd));
                if p.log_y {
                    y0 = y0.min(m);
                }
            }
        }
        let (x0, x1) = if x0 < x1 { (x0, x1) } else { (0.0, 1.0) };
        if p.log_y {
            // Bands are clipped at a hundredth of the smallest mean.
            let floor = p
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|q| q.1))
                .filter(|&m| m > 0.0)
                .fold(f64::MAX, f64::min);
            let floor = if floor < f64::MAX { floor / 100.0 } else { 1e-3 };
            let y1 = y1.max(floor * 10.0) * 1.5;
            let chart = panel_builder(area, &p.title)
                .build_cartesian_2d(x0..x1, (floor..y1).log_scale())
                .map_err(plot_err)?;
            draw_curves(chart, p, floor)
        } else {
            let (y0, y1) = padded(y0, y1);
            let chart = panel_builder(area, &p.title)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(plot_err)?;
            draw_curves(chart, p, f64::MIN)
        }
    })
}

/// The mesh, bands, lines and legend of one curve panel; values below `floor` are clipped to it.
fn draw_curves<'a, Y>(
    mut chart: ChartContext<'a, BitMapBackend<'a>, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    p: &CurvePanel,
    floor: f64,
) -> Result<()>
where
    Y: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_label_formatter(&|x| thousands(*x))
        .label_style((FONT, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    let clip = |v: f64| v.max(floor);
    for s in &p.series {
        let c = rgb(s.color);
        let good: Vec<(f64, f64, f64)> = s.points.iter().copied().filter(|p| p.1.is_finite()).collect();
        if good.iter().any(|p| p.2 > 0.0) {
            let mut band: Vec<(f64, f64)> = good.iter().map(|&(x, m, sd)| (x, clip(m + sd))).collect();
            band.extend(good.iter().rev().map(|&(x, m, sd)| (x, clip(m - sd))));
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
                .map_err(plot_err)?;
        }
        chart
            .draw_series(LineSeries::new(
                good.iter().map(|&(x, m, _)| (x, clip(m))),
                c.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(plot_err)
}

/// An axis value as the axes write it: `2k` from 1,000 on, else at most three
/// decimals without trailing zeros (`0.15`, not `0.15000000000000002`).
pub fn thousands(x: f64) -> String {
    if x.abs() >= 1000.0 {
        format!("{}k", x / 1000.0)
    } else {
        let s = format!("{x:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.into()
        }
    }
}

/// A centred moving average of (x, mean, std) points over `window` points (odd
/// or not, clipped at the ends); `window` <= 1 returns them unchanged.
pub fn smooth(points: &[(f64, f64, f64)], window: usize) -> Vec<(f64, f64, f64)> {
    if window <= 1 {
        return points.to_vec();
    }
    let half = window / 2;
    (0..points.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(points.len());
            let n = (hi - lo) as f64;
            let (m, sd) = points[lo..hi]
                .iter()
                .fold((0.0, 0.0), |(a, b), &(_, m, sd)| (a + m, b + sd));
            (points[i].0, m / n, sd / n)
        })
        .collect()
}

/// Histograms, one panel per [`BarPanel`].
pub fn bars_png(path: &Path, title: &str, panels: &[BarPanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let top = p
            .bars
            .iter()
            .flat_map(|b| b.2.iter().copied())
            .fold(0.0f64, f64::max)
            .max(0.05)
            * 1.1;
        let (lo, hi) = p.range;
        let mut chart = panel_builder(area, &p.title)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(p.x_label.as_str())
            .y_desc("fraction of draws")
            .label_style((FONT, 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        for (label, color, heights) in &p.bars {
            let width = (hi - lo) / heights.len().max(1) as f64;
            let c = rgb(*color);
            chart
                .draw_series(heights.iter().enumerate().map(|(i, &v)| {
                    let x = lo + i as f64 * width;
                    Rectangle::new([(x + width * 0.06, 0.0), (x + width * 0.94, v)], c.mix(0.6).filled())
                }))
                .map_err(plot_err)?
                .label(label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.mix(0.6).filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperMiddle)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(plot_err)
    })
}

/// Heat maps, one panel per [`HeatPanel`]; the colour scale runs from 0 (white)
/// to the panel's maximum (dark blue).
pub fn heatmaps_png(path: &Path, title: &str, panels: &[HeatPanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let (r, c) = p.values.dim();
        let max = p
            .max
            .unwrap_or_else(|| p.values.iter().copied().fold(0.0f64, f64::max))
            .max(1e-12);
        // Segmented axes put each label at its cell's centre; rows run top
        // to bottom, so row i is drawn in segment r - 1 - i.
        let mut chart = panel_builder(area, &p.title)
            .build_cartesian_2d((0..last(c)).into_segmented(), (0..last(r)).into_segmented())
            .map_err(plot_err)?;
        let x_name = |v: &SegmentValue<u32>| match *v {
            SegmentValue::CenterOf(j) if (j as usize) < c => tick(&p.x_ticks, j as usize),
            _ => String::new(),
        };
        let y_name = |v: &SegmentValue<u32>| match *v {
            SegmentValue::CenterOf(i) if (i as usize) < r => tick(&p.y_ticks, r - 1 - i as usize),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(c.min(MAX_TICKS))
            .y_labels(r.min(MAX_TICKS))
            .x_label_formatter(&x_name)
            .y_label_formatter(&y_name)
            .x_desc(p.x_label.as_str())
            .y_desc(p.y_label.as_str())
            .label_style((FONT, 13))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(p.values.indexed_iter().map(|((i, j), &v)| {
                let t = (v / max).clamp(0.0, 1.0);
                let shade = |from: f64, to: f64| (from + (to - from) * t).round() as u8;
                let color = RGBColor(shade(255.0, 8.0), shade(255.0, 48.0), shade(255.0, 107.0));
                let (x, y) = (j as u32, (r - 1 - i) as u32);
                // A cell's far edge is the next segment's start, or the axis' end.
                let edge = |v: u32, n: usize| {
                    if v + 1 >= n as u32 {
                        SegmentValue::Last
                    } else {
                        SegmentValue::Exact(v + 1)
                    }
                };
                let corners = [
                    (SegmentValue::Exact(x), edge(y, r)),
                    (edge(x, c), SegmentValue::Exact(y)),
                ];
                Rectangle::new(corners, color.filled())
            }))
            .map_err(plot_err)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panel_with_nothing_finite_gets_the_unit_range() {
        assert_eq!(padded(f64::MAX, f64::MIN), (0.0, 1.0));
        assert_eq!(padded(f64::NAN, 1.0), (0.0, 1.0));
        let (lo, hi) = padded(1.0, 3.0);
        assert!((lo - 0.9).abs() < 1e-12 && (hi - 3.1).abs() < 1e-12);
    }

    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn panel_log() -> CurvePanel {
        CurvePanel {
            title: "amplitude".into(),
            x_label: "iteration".into(),
            y_label: "mean |x|".into(),
            log_y: true,
            series: vec![Series {
                label: "STE".into(),
                color: [255, 127, 14],
                points: (1..50).map(|i| (i as f64, (i as f64).exp2(), 2.0)).collect(),
            }],
        }
    }

    #[test]
    fn axis_values_are_written_short() {
        assert_eq!(thousands(0.15000000000000002), "0.15");
        assert_eq!(thousands(500.0), "500");
        assert_eq!(thousands(2000.0), "2k");
        assert_eq!(thousands(-0.0001), "0");
        assert_eq!(thousands(0.35), "0.35");
    }

    #[test]
    fn smoothing_averages_a_centred_window() {
        let pts: Vec<(f64, f64, f64)> = (0..5).map(|i| (i as f64, i as f64, 1.0)).collect();
        let s = smooth(&pts, 3);
        assert_eq!(s[2], (2.0, 2.0, 1.0));
        assert_eq!(s[0], (0.0, 0.5, 1.0));
        assert_eq!(smooth(&pts, 1), pts);
    }

    #[test]
    fn figures_are_pngs_of_the_grid_size_with_the_series_colour_and_deterministic() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let color = [214, 39, 40];
        let panel = CurvePanel {
            title: "return".into(),
            x_label: "iteration".into(),
            y_label: "return".into(),
            log_y: false,
            series: vec![Series {
                label: "ST-DRU".into(),
                color,
                points: (0..50).map(|i| (i as f64 * 100.0, (i as f64).sqrt(), 0.3)).collect(),
            }],
        };
        let a = dir.join("a.png");
        curves_png(&a, "Test", &[panel.clone(), panel.clone(), panel.clone()], 2).unwrap();
        let (w, h, px) = decode(&a);
        assert_eq!((w, h), ((2 * PANEL.0).max(MIN_WIDTH), 2 * PANEL.1 + TITLE_H));
        let has = |c: [u8; 3]| px.chunks_exact(3).any(|p| p == c);
        assert!(has(color), "the line's colour is drawn");
        assert!(px.chunks_exact(3).filter(|p| *p == [255, 255, 255]).count() > px.len() / 6);
        let b = dir.join("b.png");
        curves_png(&b, "Test", &[panel.clone(), panel.clone(), panel], 2).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

        let bars = BarPanel {
            title: "h".into(),
            bars: vec![("x = +1".into(), [31, 119, 180], vec![0.1, 0.5, 0.4])],
            range: (0.0, 1.0),
            x_label: "output".into(),
        };
        bars_png(&dir.join("c.png"), "Bars", &[bars], 1).unwrap();
        // Bars are drawn at 60% over white: 0.6 * c + 0.4 * 255.
        let mixed = [31u8, 119, 180].map(|c| (0.6 * f64::from(c) + 0.4 * 255.0).round() as u8);
        let px = decode(&dir.join("c.png")).2;
        assert!(
            px.chunks_exact(3)
                .any(|p| p.iter().zip(mixed).all(|(&a, b)| a.abs_diff(b) <= 1)),
            "no bar of colour {mixed:?}"
        );
        let heat = HeatPanel {
            title: "m".into(),
            values: Array2::from_shape_fn((2, 8), |(i, j)| (i * j) as f64),
            x_label: "message".into(),
            y_label: "input".into(),
            x_ticks: Vec::new(),
            y_ticks: Vec::new(),
            max: None,
        };
        heatmaps_png(&dir.join("d.png"), "Heat", &[heat], 1).unwrap();
        // The maximum is drawn in the scale's darkest colour.
        assert!(decode(&dir.join("d.png")).2.chunks_exact(3).any(|p| p == [8, 48, 107]));
        assert!(curves_png(&dir.join("e.png"), "none", &[], 1).is_err());
        let mut log = panel_log();
        curves_png(&dir.join("f.png"), "Log", std::slice::from_mut(&mut log), 1).unwrap();
    }
}
