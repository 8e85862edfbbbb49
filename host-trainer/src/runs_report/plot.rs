//! Drawing the report's PNG figures (plotters, with the font that `train`'s learning curve uses:
//! `epaint_default_fonts`' Ubuntu Light, registered once, so no system fonts are needed):
//! line charts with ±2σ bands, dashed and dotted reference lines and marked points (learning
//! curves, guided vs non-guided, episode progressions), and a heat map with a value in every
//! cell (the cross-evaluation).

use crate::train::plot::{ensure_font, write_png};
use plotters::coord::ranged1d::SegmentValue;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

/// Line colours, one per series in order (matplotlib's tab10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    /// Solid, with its ±2σ band shaded.
    Solid,
    /// Dashed (a baseline policy's curve), band shaded.
    Dashed,
    /// Dotted (a constant reference), no band.
    Dotted,
}

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Style.
    pub dash: Dash,
    /// `(x, y, half-width of the band)`; a band of 0 draws none.
    pub points: Vec<(f64, f64, f64)>,
}

/// A marked point with its own legend entry (a figure read off the paper).
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Position.
    pub at: (f64, f64),
}

/// A line chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// X axis.
    pub x_label: String,
    /// Y axis.
    pub y_label: String,
    /// Lines.
    pub lines: Vec<Line>,
    /// Marks.
    pub marks: Vec<Mark>,
    /// Where the legend goes: a corner the lines leave empty.
    pub legend: SeriesLabelPosition,
}

impl Chart {
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let xs = self
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0))
            .chain(self.marks.iter().map(|m| m.at.0));
        let ys = self
            .lines
            .iter()
            .flat_map(|l| l.points.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
            .chain(self.marks.iter().map(|m| m.at.1))
            .filter(|y| y.is_finite());
        let (x0, x1) = xs.fold((0.0f64, 1e-3f64), |(a, b), x| (a.min(x), b.max(x)));
        let (y0, y1) = ys.fold((0.0f64, 1e-3f64), |(a, b), y| (a.min(y), b.max(y)));
        let pad = 0.06 * (y1 - y0).max(1e-3);
        (
            (x0, x1 * 1.02),
            (y0 - if y0 < 0.0 { pad } else { 0.0 }, y1 + pad),
        )
    }

    /// Draws the chart into `path` (PNG, `size` pixels).
    pub fn draw(&self, path: &Path, size: (u32, u32)) -> anyhow::Result<()> {
        ensure_font();
        write_png(path, |tmp| {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            root.fill(&WHITE)?;
            let ((x0, x1), (y0, y1)) = self.ranges();
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 22))
                .margin(14)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .x_label_formatter(&|x| tick(*x, x1 - x0))
                .y_label_formatter(&|y| tick(*y, y1 - y0))
                .label_style(("sans-serif", 15))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            for l in self.lines.iter().filter(|l| l.dash != Dash::Dotted) {
                if l.points.iter().any(|p| p.2 > 0.0) {
                    let upper = l.points.iter().map(|p| (p.0, p.1 + p.2));
                    let lower = l.points.iter().rev().map(|p| (p.0, p.1 - p.2));
                    chart.draw_series(std::iter::once(Polygon::new(
                        upper.chain(lower).collect::<Vec<_>>(),
                        l.color.mix(0.18).filled(),
                    )))?;
                }
            }
            for l in &self.lines {
                let pts: Vec<(f64, f64)> = l.points.iter().map(|p| (p.0, p.1)).collect();
                let (c, style) = (l.color, l.color.stroke_width(2));
                let anno = match l.dash {
                    Dash::Solid => chart.draw_series(LineSeries::new(pts, style))?,
                    Dash::Dashed => chart.draw_series(DashedLineSeries::new(pts, 9, 6, style))?,
                    Dash::Dotted => {
                        chart.draw_series(DottedLineSeries::new(pts, 0, 7, move |p| {
                            Circle::new(p, 2, c.filled())
                        }))?
                    }
                };
                let dash = l.dash;
                anno.label(l.label.as_str()).legend(move |(x, y)| {
                    let (on, off) = match dash {
                        Dash::Solid => (24, 0),
                        Dash::Dashed => (7, 4),
                        Dash::Dotted => (2, 4),
                    };
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], on, off, c.stroke_width(2))
                });
            }
            for m in &self.marks {
                let c = m.color;
                chart
                    .draw_series(std::iter::once(Cross::new(m.at, 8, c.stroke_width(3))))?
                    .label(m.label.as_str())
                    .legend(move |(x, y)| Cross::new((x + 12, y), 6, c.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .position(self.legend.clone())
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()?;
            root.present()?;
            Ok(())
        })
    }
}

/// A tick label with as many decimals as the axis span needs.
fn tick(v: f64, span: f64) -> String {
    let digits = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$}")
}

/// Viridis at `t` in [0, 1].
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 8] = [
        (68, 1, 84),
        (70, 50, 127),
        (54, 92, 141),
        (39, 127, 143),
        (31, 162, 136),
        (74, 194, 110),
        (160, 219, 57),
        (254, 232, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = t * (STOPS.len() - 1) as f64;
    let i = (f.floor() as usize).min(STOPS.len() - 2);
    let w = f - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * w).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// A heat map: `values[r][c]` coloured per column (each column scaled to its own min..max,
/// so the colour says which row is best at that column), `text[r][c]` written in each cell.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// X axis (columns).
    pub x_label: String,
    /// Row names, top to bottom.
    pub rows: Vec<String>,
    /// Column names, left to right.
    pub cols: Vec<String>,
    /// Values (colour).
    pub values: Vec<Vec<f64>>,
    /// Cell texts.
    pub text: Vec<Vec<String>>,
    /// Trailing rows left out of each column's scale (a baseline far below the rest; its
    /// colour is clamped).
    pub unscaled_rows: usize,
}

impl HeatMap {
    /// Draws the heat map into `path` (PNG; the size follows the grid).
    pub fn draw(&self, path: &Path) -> anyhow::Result<()> {
        ensure_font();
        let (nr, nc) = (self.rows.len(), self.cols.len());
        anyhow::ensure!(nr > 0 && nc > 0, "an empty heat map");
        let longest = self
            .rows
            .iter()
            .map(|r| r.chars().count())
            .max()
            .unwrap_or(4);
        let left = (longest as u32 * 9 + 20).clamp(80, 360);
        let title_px = self.title.chars().count() as u32 * 10 + 40;
        let size = (
            (left + 40 + 150 * nc as u32).max(title_px),
            110 + 56 * nr as u32,
        );
        write_png(path, |tmp| {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(left)
                .build_cartesian_2d(
                    // Integer ranges are inclusive here: `0..n-1` gives n segments.
                    (0..nc - 1).into_segmented(),
                    (0..nr - 1).into_segmented(),
                )?;
            let cols = self.cols.clone();
            let rows = self.rows.clone();
            let name = |names: &[String], v: &SegmentValue<usize>| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(self.x_label.as_str())
                .x_labels(nc)
                .y_labels(nr)
                .x_label_formatter(&|v| name(&cols, v))
                // Row 0 at the top.
                .y_label_formatter(&|v| match v {
                    SegmentValue::CenterOf(i) if *i < nr => rows[nr - 1 - *i].clone(),
                    _ => String::new(),
                })
                .label_style(("sans-serif", 15))
                .draw()?;
            for c in 0..nc {
                let scaled = nr.saturating_sub(self.unscaled_rows).max(1);
                let col: Vec<f64> = (0..scaled)
                    .map(|r| self.values[r][c])
                    .filter(|v| v.is_finite())
                    .collect();
                let lo = col.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                for r in 0..nr {
                    let v = self.values[r][c];
                    let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                    let y = nr - 1 - r;
                    let fill = viridis(t);
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [
                            (SegmentValue::Exact(c), SegmentValue::Exact(y)),
                            (SegmentValue::Exact(c + 1), SegmentValue::Exact(y + 1)),
                        ],
                        fill.filled(),
                    )))?;
                    let ink = if t > 0.6 { BLACK } else { WHITE };
                    let style = TextStyle::from(("sans-serif", 16).into_font())
                        .color(&ink)
                        .pos(plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Center,
                        ));
                    chart.draw_series(std::iter::once(Text::new(
                        self.text[r][c].clone(),
                        (SegmentValue::CenterOf(c), SegmentValue::CenterOf(y)),
                        style,
                    )))?;
                }
            }
            root.present()?;
            Ok(())
        })
    }
}
