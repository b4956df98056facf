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
    /// The curves.
    pub series: Vec<Series>,
}

/// One histogram panel: bar heights over equal bins of `range`.
#[derive(Debug, Clone)]
pub struct BarPanel {
    /// Panel caption.
    pub title: String,
    /// Bar heights (fractions), one per bin.
    pub heights: Vec<f64>,
    /// The bins' span.
    pub range: (f64, f64),
    /// Bar colour.
    pub color: [u8; 3],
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
}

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
    let (w, h) = (PANEL.0 * cols as u32, PANEL.1 * rows as u32 + TITLE_H);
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
    crate::analysis::write_atomic(path, &png_bytes)
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Curves (mean over seeds with a shaded mean ± std band), one panel per [`CurvePanel`].
pub fn curves_png(path: &Path, title: &str, panels: &[CurvePanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let pts = p.series.iter().flat_map(|s| s.points.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, m, sd) in pts {
            if m.is_finite() {
                (x0, x1) = (x0.min(x), x1.max(x));
                (y0, y1) = (y0.min(m - sd), y1.max(m + sd));
            }
        }
        let (x0, x1) = if x0 < x1 { (x0, x1) } else { (0.0, 1.0) };
        let (y0, y1) = padded(y0, y1);
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FONT, 17))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(p.x_label.as_str())
            .y_desc(p.y_label.as_str())
            .x_label_formatter(&|x| {
                if x.abs() >= 1000.0 {
                    format!("{}k", x / 1000.0)
                } else {
                    format!("{x}")
                }
            })
            .label_style((FONT, 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        for s in &p.series {
            let c = rgb(s.color);
            let good: Vec<(f64, f64, f64)> = s.points.iter().copied().filter(|p| p.1.is_finite()).collect();
            if good.iter().any(|p| p.2 > 0.0) {
                let mut band: Vec<(f64, f64)> = good.iter().map(|&(x, m, sd)| (x, m + sd)).collect();
                band.extend(good.iter().rev().map(|&(x, m, sd)| (x, m - sd)));
                chart
                    .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
                    .map_err(plot_err)?;
            }
            chart
                .draw_series(LineSeries::new(good.iter().map(|&(x, m, _)| (x, m)), c.stroke_width(2)))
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
    })
}

/// Histograms, one panel per [`BarPanel`].
pub fn bars_png(path: &Path, title: &str, panels: &[BarPanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let n = p.heights.len().max(1);
        let top = p.heights.iter().copied().fold(0.0f64, f64::max).max(0.05) * 1.1;
        let (lo, hi) = p.range;
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FONT, 17))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(56)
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
        let width = (hi - lo) / n as f64;
        let c = rgb(p.color);
        chart
            .draw_series(p.heights.iter().enumerate().map(|(i, &v)| {
                let x = lo + i as f64 * width;
                Rectangle::new([(x + width * 0.06, 0.0), (x + width * 0.94, v)], c.filled())
            }))
            .map_err(plot_err)?;
        Ok(())
    })
}

/// Heat maps, one panel per [`HeatPanel`]; the colour scale runs from 0 (white)
/// to the panel's maximum (dark blue).
pub fn heatmaps_png(path: &Path, title: &str, panels: &[HeatPanel], cols: usize) -> Result<()> {
    figure(path, title, panels, cols, |area, p| {
        let (r, c) = p.values.dim();
        let max = p.values.iter().copied().fold(0.0f64, f64::max).max(1e-12);
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FONT, 17))
            .margin(10)
            .x_label_area_size(38)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..c as f64, r as f64..0.0)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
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
                Rectangle::new([(j as f64, i as f64), (j as f64 + 1.0, i as f64 + 1.0)], color.filled())
            }))
            .map_err(plot_err)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    #[test]
    fn figures_are_pngs_of_the_grid_size_with_the_series_colour_and_deterministic() {
        let dir = std::env::temp_dir().join(format!("disco-plot-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let color = [214, 39, 40];
        let panel = CurvePanel {
            title: "return".into(),
            x_label: "iteration".into(),
            y_label: "return".into(),
            series: vec![Series {
                label: "ST-DRU".into(),
                color,
                points: (0..50).map(|i| (i as f64 * 100.0, (i as f64).sqrt(), 0.3)).collect(),
            }],
        };
        let a = dir.join("a.png");
        curves_png(&a, "Test", &[panel.clone(), panel.clone(), panel.clone()], 2).unwrap();
        let (w, h, px) = decode(&a);
        assert_eq!((w, h), (2 * PANEL.0, 2 * PANEL.1 + TITLE_H));
        let has = |c: [u8; 3]| px.chunks_exact(3).any(|p| p == c);
        assert!(has(color), "the line's colour is drawn");
        assert!(px.chunks_exact(3).filter(|p| *p == [255, 255, 255]).count() > px.len() / 6);
        let b = dir.join("b.png");
        curves_png(&b, "Test", &[panel.clone(), panel.clone(), panel], 2).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

        let bars = BarPanel {
            title: "h".into(),
            heights: vec![0.1, 0.5, 0.4],
            range: (0.0, 1.0),
            color: [31, 119, 180],
            x_label: "output".into(),
        };
        bars_png(&dir.join("c.png"), "Bars", &[bars], 1).unwrap();
        assert!(decode(&dir.join("c.png"))
            .2
            .chunks_exact(3)
            .any(|p| p == [31, 119, 180]));
        let heat = HeatPanel {
            title: "m".into(),
            values: Array2::from_shape_fn((2, 8), |(i, j)| (i * j) as f64),
            x_label: "message".into(),
            y_label: "input".into(),
        };
        heatmaps_png(&dir.join("d.png"), "Heat", &[heat], 1).unwrap();
        // The maximum is drawn in the scale's darkest colour.
        assert!(decode(&dir.join("d.png")).2.chunks_exact(3).any(|p| p == [8, 48, 107]));
        assert!(curves_png(&dir.join("e.png"), "none", &[], 1).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
