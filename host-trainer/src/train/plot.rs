//! The learning-curve figure (`learning_curve.png`): the evaluation headline (edges per step
//! over the last 100 steps, or the localized fraction at the end) against episodes and against
//! wall-clock minutes, with the random policy as a dashed reference. Text is drawn with a font
//! that ships inside a crate (`epaint_default_fonts`' Ubuntu Light), so no system fonts are
//! needed.

use super::config::Task;
use super::metrics::EvalRecord;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Registers the bundled font once (every PNG this crate draws uses it).
pub(crate) fn ensure_font() {
    FONT.call_once(|| {
        // Registration only fails on a malformed font; the bundled one is not.
        let _ = register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Writes the PNG `path` all or nothing: `draw` renders into a hidden temporary beside it
/// (named `*.png`, so the encoder knows the format), which is renamed into place when done and
/// removed when drawing or renaming fails. The error names `path`.
pub(crate) fn write_png(
    path: &Path,
    draw: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp.png", std::process::id()));
    let result = draw(&tmp).and_then(|()| Ok(std::fs::rename(&tmp, path)?));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))
}

/// Draws the learning curve of `records` into `path` (PNG, 1200 × 450).
pub fn learning_curve(
    path: &Path,
    task: Task,
    title: &str,
    records: &[EvalRecord],
    random_baseline: f64,
) -> anyhow::Result<()> {
    ensure_font();
    let label = match task {
        Task::Graph => "edges per step, last 100 steps",
        Task::Localization => "localized fraction at t = T",
    };
    write_png(path, |tmp| {
        let root = BitMapBackend::new(&tmp, (1200, 450)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let panels = root.split_evenly((1, 2));
        let ys: Vec<f64> = records.iter().map(|r| r.eval.headline()).collect();
        let y_max = ys
            .iter()
            .copied()
            .chain([random_baseline, 1e-3])
            .fold(f64::MIN, f64::max)
            * 1.1;
        let y_min = ys.iter().copied().chain([0.0]).fold(f64::MAX, f64::min);
        let xs_ep: Vec<f64> = records.iter().map(|r| r.episode as f64).collect();
        let xs_min: Vec<f64> = records.iter().map(|r| r.wall_s / 60.0).collect();
        for (panel, xs, x_label) in [
            (&panels[0], &xs_ep, "episodes"),
            (&panels[1], &xs_min, "wall-clock minutes"),
        ] {
            let x_max = xs.iter().copied().fold(1e-3, f64::max) * 1.02;
            let mut chart = ChartBuilder::on(panel)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..x_max, y_min..y_max)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(label)
                .label_style(("sans-serif", 15))
                .draw()?;
            chart
                .draw_series(LineSeries::new(
                    xs.iter().copied().zip(ys.iter().copied()),
                    BLUE.stroke_width(2),
                ))?
                .label("guided DDPG (eval, no noise)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
            chart.draw_series(
                xs.iter()
                    .zip(&ys)
                    .map(|(&x, &y)| Circle::new((x, y), 3, BLUE.filled())),
            )?;
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, random_baseline), (x_max, random_baseline)],
                    6,
                    4,
                    RED.stroke_width(1),
                ))?
                .label("random policy")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()?;
        }
        root.present()?;
        Ok(())
    })
}
