//! What a run leaves behind for a person: the summary tables and the CSV
//! time series (from `nncomp_controller::report`), and the figures (the
//! paper's Figs. 3-8) as SVG.

use std::io;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

pub use nncomp_controller::report::*;
pub use nncomp_core::cli::realtime_text;

use nncomp_controller::tracking::Record;
use nncomp_core::wire;

/// One line of a figure.
pub struct Series<'a> {
    /// Its legend.
    pub label: &'a str,
    /// Its colour.
    pub color: RGBColor,
    /// `(t, y)` points in time order.
    pub points: Vec<(f64, f64)>,
}

/// The colours of the figures, in the order lines are added.
pub const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Draws `series` against time into the SVG file `path`, the time axis
/// spanning the points.
pub fn plot_lines(path: &Path, caption: &str, y_label: &str, series: &[Series]) -> io::Result<()> {
    draw(path, caption, y_label, series)
        .map_err(|e| io::Error::other(format!("{}: {e}", path.display())))
}

/// Writes the three figures into `dir` and returns their paths:
/// `position_error.svg` and `force_error.svg` (with and without the NN, the
/// paper's Figs. 3-4 and 6-7) and `nn_output.svg` (the NN's output per
/// joint, v1 and v2 for the five-bar: Figs. 5 and 8). Any robot's records:
/// the position error is the first free coordinate's (along the path).
pub fn plot_figures(
    dir: &Path,
    title: &str,
    with_nn: &[Record],
    without_nn: &[Record],
) -> io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let pick = |records: &[Record], f: &dyn Fn(&Record) -> f64| -> Vec<(f64, f64)> {
        // Every 10th sample is plenty for a 12 s figure and keeps the SVG small.
        records.iter().step_by(10).map(|r| (r.t, f(r))).collect()
    };
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    // The joints' colours, the five-bar's two first.
    const JOINT_COLOURS: [RGBColor; wire::MAX_JOINTS] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    const JOINT_LABELS: [&str; wire::MAX_JOINTS] = ["v1", "v2", "v3", "v4", "v5", "v6", "v7", "v8"];
    let joints = with_nn.first().map_or(2, |r| r.joints as usize);
    let nn_series = (0..joints.min(wire::MAX_JOINTS))
        .map(|j| Series {
            label: JOINT_LABELS[j],
            color: JOINT_COLOURS[j],
            points: pick(with_nn, &|r| r.v[j]),
        })
        .collect();
    let figures = [
        (
            "position_error.svg",
            format!("{title}: position error e_p"),
            "e_p [mm]",
            vec![
                Series {
                    label: "with NN",
                    color: blue,
                    points: pick(with_nn, &|r| r.e_p[0] * 1e3),
                },
                Series {
                    label: "without NN",
                    color: orange,
                    points: pick(without_nn, &|r| r.e_p[0] * 1e3),
                },
            ],
        ),
        (
            "force_error.svg",
            format!("{title}: force error lambda - lambda_d"),
            "force error [N]",
            vec![
                Series {
                    label: "with NN",
                    color: blue,
                    points: pick(with_nn, &|r| r.force_error),
                },
                Series {
                    label: "without NN",
                    color: orange,
                    points: pick(without_nn, &|r| r.force_error),
                },
            ],
        ),
        (
            "nn_output.svg",
            format!("{title}: NN output v"),
            "v [N m]",
            nn_series,
        ),
    ];
    let mut written = Vec::new();
    for (file, caption, y_label, series) in figures {
        let path = dir.join(file);
        draw(&path, &caption, y_label, &series)
            .map_err(|e| io::Error::other(format!("{}: {e}", path.display())))?;
        written.push(path);
    }
    Ok(written)
}

/// A heat map into the SVG file `path`: `values[row][column]` over the
/// labelled columns (x) and rows (y), each cell coloured on a log scale
/// from `low` (blue) through 1 (white) to `high` (red) and printed; `None`
/// is drawn grey ("failed").
pub fn plot_heatmap(
    path: &Path,
    caption: &str,
    (x_name, x_labels): (&str, &[String]),
    (y_name, y_labels): (&str, &[String]),
    values: &[Vec<Option<f64>>],
    (low, high): (f64, f64),
) -> io::Result<()> {
    heatmap(
        path,
        caption,
        (x_name, x_labels),
        (y_name, y_labels),
        values,
        (low, high),
    )
    .map_err(|e| io::Error::other(format!("{}: {e}", path.display())))
}

fn heatmap(
    path: &Path,
    caption: &str,
    (x_name, x_labels): (&str, &[String]),
    (y_name, y_labels): (&str, &[String]),
    values: &[Vec<Option<f64>>],
    (low, high): (f64, f64),
) -> Result<(), Box<dyn std::error::Error>> {
    let (nx, ny) = (x_labels.len(), y_labels.len());
    let root =
        SVGBackend::new(path, (120 + 110 * nx as u32, 120 + 60 * ny as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
    // Cells span [i, i + 1]: a label at each centre, nothing at the edges.
    let at_centre = |labels: &[String], v: f64| {
        let i = (v - 0.5).round();
        if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
            labels.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let x_formatter = |x: &f64| at_centre(x_labels, *x);
    let y_formatter = |y: &f64| at_centre(y_labels, *y);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(nx * 2 + 1)
        .y_labels(ny * 2 + 1)
        .x_label_formatter(&x_formatter)
        .y_label_formatter(&y_formatter)
        .x_desc(x_name)
        .y_desc(y_name)
        .draw()?;
    let colour = |v: f64| {
        // log scale: low -> blue, 1 -> white, high -> red.
        let t = if v >= 1.0 {
            (v.ln() / high.ln()).clamp(0.0, 1.0)
        } else {
            -(v.ln() / low.ln()).clamp(0.0, 1.0)
        };
        let fade = |c: f64| (255.0 * (1.0 - t.abs()) + c * t.abs()) as u8;
        if t >= 0.0 {
            RGBColor(fade(214.0), fade(39.0), fade(40.0))
        } else {
            RGBColor(fade(31.0), fade(119.0), fade(180.0))
        }
    };
    for (row, cells) in values.iter().enumerate() {
        for (col, cell) in cells.iter().enumerate() {
            let (x, y) = (col as f64, row as f64);
            let fill = cell.map_or(RGBColor(190, 190, 190), colour);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x, y), (x + 1.0, y + 1.0)],
                fill.filled(),
            )))?;
            let text = cell.map_or_else(|| "failed".to_owned(), |v| format!("{v:.2}"));
            chart.draw_series(std::iter::once(Text::new(
                text,
                (x + 0.35, y + 0.6),
                ("sans-serif", 15).into_font(),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

fn draw(
    path: &Path,
    caption: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), Box<dyn std::error::Error>> {
    let all = series.iter().flat_map(|s| s.points.iter());
    let (mut x_min, mut x_max) = (f64::INFINITY, 0.0_f64);
    let (mut y_min, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
        x_min = x_min.min(x);
        x_max = x_max.max(x);
        if y.is_finite() {
            y_min = y_min.min(y);
            y_max = y_max.max(y);
        }
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (-1.0, 1.0);
    }
    let pad = ((y_max - y_min) * 0.05).max(1e-9);
    let root = SVGBackend::new(path, (900, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            x_min.min(x_max)..x_max.max(x_min + 1e-9),
            (y_min - pad)..(y_max + pad),
        )?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .draw()?;
    for s in series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realtime_settings_read_as_one_line_with_the_refusals() {
        let granted = serde_json::json!({
            "mlockall": true, "fifo_priority": 80, "cpu_affinity": [1],
            "cpu_dma_latency_zero": true, "spin_margin_us": 50, "refused": []
        });
        assert_eq!(
            realtime_text(&granted),
            "FIFO 80, CPUs [1], mlockall, cpu_dma_latency 0, spin 50 us"
        );
        let refused = serde_json::json!({
            "mlockall": false, "fifo_priority": null, "cpu_affinity": [],
            "cpu_dma_latency_zero": false, "spin_margin_us": 0,
            "refused": ["SCHED_FIFO 80: Operation not permitted"]
        });
        assert_eq!(
            realtime_text(&refused),
            "SCHED_OTHER; refused: SCHED_FIFO 80: Operation not permitted"
        );
    }
}
