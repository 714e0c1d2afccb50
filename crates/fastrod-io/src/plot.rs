//! Figures people look at: line charts and box plots, each written as PNG and SVG.
//!
//! Built on `plotters` (pure Rust); text is drawn with DejaVu Sans, shipped in
//! `assets/` under its free licence (`assets/DejaVuSans-LICENSE.txt`), so figures look the
//! same on every machine.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // the bundled font is a valid TrueType file; a failure would only lose the text
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Why a figure could not be drawn.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Drawing or writing failed.
    #[error("cannot draw `{path}`: {message}")]
    Draw {
        /// The file.
        path: String,
        /// What the backend said.
        message: String,
    },
    /// Nothing finite to draw.
    #[error("figure `{0}` has no finite data to draw")]
    Empty(String),
}

/// One line of a chart; build it with [`Series::line`] or [`Series::markers`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// `(x, y)` points, drawn in order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Draw as markers only (no line).
    pub markers_only: bool,
    /// Palette index; by default the series' position in its chart.
    pub color: Option<usize>,
}

impl Series {
    /// A line through `points`.
    #[must_use]
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            markers_only: false,
            color: None,
        }
    }

    /// Markers at `points`, no line.
    #[must_use]
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            markers_only: true,
            color: None,
        }
    }

    /// The same series drawn in palette colour `index` (8 colours, cycled).
    #[must_use]
    pub fn with_color(mut self, index: usize) -> Series {
        self.color = Some(index);
        self
    }
}

/// A line chart.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Logarithmic y axis (non-positive values are skipped).
    pub log_y: bool,
    /// The lines.
    pub series: Vec<Series>,
}

/// A box plot: one box (quartiles, whiskers at the 5th and 95th percentiles, median line)
/// per group.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct BoxPlot {
    /// Title above the plot.
    pub title: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// `(name, values)` per box.
    pub groups: Vec<(String, Vec<f64>)>,
}

/// A panel of a [`Figure`].
#[derive(Clone, Debug, PartialEq)]
pub enum Panel {
    /// A line chart.
    Lines(LineChart),
    /// A box plot.
    Boxes(BoxPlot),
}

/// Several panels on a grid, written as `<stem>.png` and `<stem>.svg`.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub columns: usize,
    /// Size of one panel in pixels.
    pub panel_size: (u32, u32),
}

impl Figure {
    /// A figure of one panel.
    #[must_use]
    pub fn single(panel: Panel) -> Figure {
        Figure {
            panels: vec![panel],
            columns: 1,
            panel_size: (900, 560),
        }
    }

    /// Draws the figure into `<stem>.png` and `<stem>.svg`; returns both paths.
    ///
    /// # Errors
    /// [`PlotError`] when a file cannot be written or there is nothing to draw.
    pub fn save(&self, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
        register_font();
        let cols = self.columns.max(1);
        let rows = self.panels.len().div_ceil(cols).max(1);
        let size = (
            self.panel_size.0 * cols as u32,
            self.panel_size.1 * rows as u32,
        );
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        let err = |p: &Path, e: String| PlotError::Draw {
            path: p.display().to_string(),
            message: e,
        };
        // drawn in memory, then each file written atomically (crate::atomic)
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            self.draw(&root, rows, cols, &png)?;
            root.present().map_err(|e| err(&png, e.to_string()))?;
        }
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
            self.draw(&root, rows, cols, &svg)?;
            root.present().map_err(|e| err(&svg, e.to_string()))?;
        }
        crate::atomic::write_atomic(&png, |f| {
            let mut encoder = png::Encoder::new(f, size.0, size.1);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut w = encoder.write_header().map_err(std::io::Error::other)?;
            w.write_image_data(&rgb).map_err(std::io::Error::other)?;
            w.finish().map_err(std::io::Error::other)
        })
        .map_err(|e| err(&png, e.to_string()))?;
        crate::atomic::write_bytes(&svg, text.as_bytes()).map_err(|e| err(&svg, e.to_string()))?;
        Ok([png, svg])
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        rows: usize,
        cols: usize,
        path: &Path,
    ) -> Result<(), PlotError> {
        let err = |e: String| PlotError::Draw {
            path: path.display().to_string(),
            message: e,
        };
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            match panel {
                Panel::Lines(c) => draw_lines(c, area).map_err(err)?,
                Panel::Boxes(b) => draw_boxes(b, area).map_err(err)?,
            }
        }
        Ok(())
    }
}

impl LineChart {
    /// Draws this chart alone into `<stem>.png` and `<stem>.svg`.
    ///
    /// # Errors
    /// As [`Figure::save`].
    pub fn save(&self, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
        Figure::single(Panel::Lines(self.clone())).save(stem)
    }
}

impl BoxPlot {
    /// Draws this plot alone into `<stem>.png` and `<stem>.svg`.
    ///
    /// # Errors
    /// As [`Figure::save`].
    pub fn save(&self, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
        Figure::single(Panel::Boxes(self.clone())).save(stem)
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Compact tick labels: `0.25`, `120`, `1e-5`, `2.5e-7`.
fn tick(v: &f64) -> String {
    let v = *v;
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{:.4}", v);
        let s = s.trim_end_matches('0').trim_end_matches('.');
        return s.to_string();
    }
    let s = format!("{v:.2e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let m = m.trim_end_matches('0').trim_end_matches('.');
    format!("{m}e{e}")
}

fn range(values: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    if log {
        let (lo, hi) = if hi / lo < 10.0 {
            (lo / 3.0, hi * 3.0)
        } else {
            (lo / 1.5, hi * 1.5)
        };
        return Some((lo, hi));
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.1
    };
    Some((lo - pad, hi + pad))
}

fn draw_lines<DB: DrawingBackend>(
    c: &LineChart,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let xs = c.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = c.series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    let (Some(xr), Some(yr)) = (range(xs, false), range(ys, c.log_y)) else {
        return Err(format!("panel `{}` has no finite data", c.title));
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&c.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(&c.x_label)
                .y_desc(&c.y_label)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in c.series.iter().enumerate() {
                let color = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite() && (!c.log_y || p.1 > 0.0))
                    .collect();
                if s.markers_only {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                        .map_err(|e| e.to_string())?
                        .label(&s.name)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(|e| e.to_string())?
                        .label(&s.name)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                }
            }
            if c.series.iter().any(|s| !s.name.is_empty()) {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 15))
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }};
    }
    if c.log_y {
        finish!(
            builder
                .build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
                .map_err(|e| e.to_string())?
        );
    } else {
        finish!(
            builder
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(|e| e.to_string())?
        );
    }
    Ok(())
}

/// `q`-quantile of sorted values (linear interpolation).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

fn draw_boxes<DB: DrawingBackend>(
    b: &BoxPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let stats: Vec<(String, [f64; 5])> = b
        .groups
        .iter()
        .filter_map(|(name, v)| {
            let mut s: Vec<f64> = v
                .iter()
                .copied()
                .filter(|x| x.is_finite() && (!b.log_y || *x > 0.0))
                .collect();
            if s.is_empty() {
                return None;
            }
            s.sort_by(f64::total_cmp);
            Some((
                name.clone(),
                [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| quantile(&s, q)),
            ))
        })
        .collect();
    let Some(yr) = range(stats.iter().flat_map(|(_, q)| q.iter().copied()), b.log_y) else {
        return Err(format!("panel `{}` has no finite data", b.title));
    };
    let n = stats.len();
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&b.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80);
    let names: Vec<String> = stats.iter().map(|(s, _)| s.clone()).collect();
    let fmt = move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].clone()
        } else {
            String::new()
        }
    };
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n + 2)
                .x_label_formatter(&fmt)
                .y_label_formatter(&tick)
                .y_desc(&b.y_label)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, (_, q)) in stats.iter().enumerate() {
                let x = i as f64;
                let color = PALETTE[i % PALETTE.len()];
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.3, q[1]), (x + 0.3, q[3])],
                        color.mix(0.35).filled(),
                    )))
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.3, q[1]), (x + 0.3, q[3])],
                        color.stroke_width(2),
                    )))
                    .map_err(|e| e.to_string())?;
                let lines = [
                    vec![(x - 0.3, q[2]), (x + 0.3, q[2])],
                    vec![(x, q[0]), (x, q[1])],
                    vec![(x, q[3]), (x, q[4])],
                    vec![(x - 0.15, q[0]), (x + 0.15, q[0])],
                    vec![(x - 0.15, q[4]), (x + 0.15, q[4])],
                ];
                for l in lines {
                    chart
                        .draw_series(std::iter::once(PathElement::new(l, BLACK.stroke_width(2))))
                        .map_err(|e| e.to_string())?;
                }
            }
        }};
    }
    let xr = -0.7..(n as f64 - 0.3);
    if b.log_y {
        finish!(
            builder
                .build_cartesian_2d(xr, (yr.0..yr.1).log_scale())
                .map_err(|e| e.to_string())?
        );
    } else {
        finish!(
            builder
                .build_cartesian_2d(xr, yr.0..yr.1)
                .map_err(|e| e.to_string())?
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_written_as_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let lines = LineChart {
            title: "loss".into(),
            x_label: "epoch".into(),
            y_label: "J".into(),
            log_y: true,
            series: vec![
                Series::line(
                    "train",
                    (1..50).map(|i| (i as f64, 100.0 / i as f64)).collect(),
                ),
                Series::markers("validation", vec![(10.0, 9.0), (20.0, 4.0)]),
            ],
        };
        let boxes = BoxPlot {
            title: "time per frame".into(),
            y_label: "s".into(),
            log_y: true,
            groups: vec![
                ("nn".into(), vec![1e-6, 2e-6, 3e-6]),
                ("fb".into(), vec![0.1, 0.2, 0.5]),
            ],
        };
        let fig = Figure {
            panels: vec![Panel::Lines(lines.clone()), Panel::Boxes(boxes)],
            columns: 2,
            panel_size: (600, 400),
        };
        let stem = std::env::var_os("FASTROD_KEEP_PLOT")
            .map_or_else(|| dir.path().join("fig"), PathBuf::from);
        let [png, svg] = fig.save(&stem).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 5_000);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(
            text.contains("<svg") && text.contains("validation") && text.contains("time per frame")
        );
        let empty = LineChart {
            title: "empty".into(),
            ..Default::default()
        };
        assert!(empty.save(&dir.path().join("e")).is_err());
    }
}
