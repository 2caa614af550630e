//! What a run leaves behind for a person: the summary table, the CSV time
//! series and the figures (the paper's Figs. 3-8) as SVG.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::sim::{Sample, Summary};

/// Header of the CSV time series; one column per [`Sample`] field, SI units.
pub const CSV_HEADER: &str = "t,r_p,r_pd,lambda,lambda_d,e_p,force_error,s,v1,v2,u1,u2";

/// The human-readable summary table.
pub fn summary_table(s: &Summary) -> String {
    let mut out = String::new();
    let rows: [(&str, String); 12] = [
        ("preset", s.preset.clone()),
        ("nn", s.nn.to_string()),
        (
            "duration",
            format!("{} s ({} cycles)", s.duration_s, s.cycles),
        ),
        (
            "error window",
            format!("[{} s, {} s]", s.window_from_s, s.duration_s),
        ),
        (
            "position error rms",
            format!("{:.4e} m", s.position_error_rms_m),
        ),
        (
            "position error max",
            format!("{:.4e} m", s.position_error_max_m),
        ),
        ("force error rms", format!("{:.4e} N", s.force_error_rms_n)),
        ("force error max", format!("{:.4e} N", s.force_error_max_n)),
        ("s rms", format!("{:.4e} m/s", s.s_rms)),
        (
            "constraint drift max",
            format!("{:.3e} m", s.constraint_drift_max_m),
        ),
        ("nn weight norm", format!("{:.4}", s.nn_weight_norm)),
        ("nn frozen", s.nn_frozen.to_string()),
    ];
    for (name, value) in &rows {
        let _ = writeln!(out, "{name:<22} {value}");
    }
    out
}

/// The human-readable table of a two-process run (`nncomp run`), from its
/// merged JSON summary.
pub fn run_table(v: &serde_json::Value) -> String {
    let mut out = String::new();
    if let Ok(summary) = serde_json::from_value::<Summary>(v.clone()) {
        out.push_str(&summary_table(&summary));
    }
    for key in [
        "mode",
        "instance",
        "plant_pid",
        "controller_pid",
        "wall_time_s",
    ] {
        if let Some(x) = v.get(key) {
            let _ = writeln!(
                out,
                "{:<22} {}",
                key.replace('_', " "),
                x.to_string().trim_matches('"')
            );
        }
    }
    if let Some(t) = v.get("timing") {
        if let Ok(t) = serde_json::from_value::<crate::rt::stats::CycleTiming>(t.clone()) {
            out.push_str(&timing_table(&t));
        }
        for key in [
            "deadline_misses",
            "skipped_periods",
            "stale_states",
            "warm_ups",
        ] {
            if let Some(x) = t.get(key) {
                let _ = writeln!(out, "{:<22} {x}", key.replace('_', " "));
            }
        }
    }
    if let Some(r) = v.get("realtime") {
        let _ = writeln!(out, "realtime controller    {}", realtime_text(r));
    }
    if let Some(r) = v.get("plant").and_then(|p| p.get("realtime")) {
        let _ = writeln!(out, "realtime plant         {}", realtime_text(r));
    }
    if let Some(p) = v.get("plant").filter(|p| p.is_object()) {
        let n = |k: &str| p.get(k).and_then(serde_json::Value::as_u64).unwrap_or(0);
        let _ = writeln!(
            out,
            "plant                  {} samples; {} commands applied; rejected {} non-finite, {} over limit, {} stale, {} wrong layout; {} watchdog trips; {} safe-torque samples",
            n("samples"),
            n("commands_applied"),
            n("commands_rejected_nonfinite"),
            n("commands_rejected_limit"),
            n("commands_rejected_stale"),
            n("commands_rejected_version"),
            n("watchdog_trips"),
            n("safe_torque_cycles")
        );
    }
    out
}

/// The real-time settings in force (a summary's `realtime` object) in one
/// line, e.g. `FIFO 80, CPUs [1], mlockall, cpu_dma_latency 0`, with what
/// the system refused.
pub fn realtime_text(r: &serde_json::Value) -> String {
    let mut parts = Vec::new();
    match r.get("fifo_priority").and_then(serde_json::Value::as_u64) {
        Some(p) => parts.push(format!("FIFO {p}")),
        None => parts.push("SCHED_OTHER".to_owned()),
    }
    if let Some(cpus) = r
        .get("cpu_affinity")
        .and_then(serde_json::Value::as_array)
        .filter(|a| !a.is_empty())
    {
        parts.push(format!("CPUs {}", serde_json::Value::Array(cpus.clone())));
    }
    if r.get("mlockall") == Some(&serde_json::Value::Bool(true)) {
        parts.push("mlockall".to_owned());
    }
    if r.get("cpu_dma_latency_zero") == Some(&serde_json::Value::Bool(true)) {
        parts.push("cpu_dma_latency 0".to_owned());
    }
    if let Some(m) = r
        .get("spin_margin_us")
        .and_then(serde_json::Value::as_u64)
        .filter(|&m| m > 0)
    {
        parts.push(format!("spin {m} us"));
    }
    let mut text = parts.join(", ");
    if let Some(refused) = r
        .get("refused")
        .and_then(serde_json::Value::as_array)
        .filter(|a| !a.is_empty())
    {
        let reasons: Vec<&str> = refused.iter().filter_map(|x| x.as_str()).collect();
        text.push_str(&format!("; refused: {}", reasons.join("; ")));
    }
    text
}

/// The timing percentiles as a small table (us).
pub fn timing_table(t: &crate::rt::stats::CycleTiming) -> String {
    let mut out = String::from("timing [us]            p50      p99      p99.9    max\n");
    for (name, p) in [
        ("wake lateness", &t.wake_lateness_us),
        ("execution", &t.execution_us),
        ("state age", &t.state_age_us),
        ("round trip", &t.round_trip_us),
        ("period", &t.period_us),
        ("  exec: receive", &t.execution_phases.receive_us),
        ("  exec: law", &t.execution_phases.law_us),
        ("  exec: publish", &t.execution_phases.publish_us),
    ] {
        let _ = writeln!(
            out,
            "{name:<22} {:<8.1} {:<8.1} {:<8.1} {:.1}",
            p.p50, p.p99, p.p999, p.max
        );
    }
    out
}

/// Writes the samples as CSV with [`CSV_HEADER`].
pub fn write_csv(path: &Path, samples: &[Sample]) -> io::Result<()> {
    let mut w = io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{CSV_HEADER}")?;
    for s in samples {
        write_csv_row(&mut w, s)?;
    }
    w.flush()
}

/// Writes one sample as a CSV row (the columns of [`CSV_HEADER`]).
pub fn write_csv_row(w: &mut impl Write, s: &Sample) -> io::Result<()> {
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{},{},{},{}",
        s.t, s.r_p, s.r_pd, s.lambda, s.lambda_d, s.e_p, s.force_error, s.s, s.v1, s.v2, s.u1, s.u2
    )
}

/// Reads a CSV written by [`write_csv`] (or by `nncomp record`).
pub fn read_csv(path: &Path) -> io::Result<Vec<Sample>> {
    let text = std::fs::read_to_string(path)?;
    let bad = |line: usize, why: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}:{line}: {why}", path.display()),
        )
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, header)) if header.trim() == CSV_HEADER => {}
        _ => return Err(bad(1, &format!("expected the header `{CSV_HEADER}`"))),
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|f| f.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| bad(i + 1, &e.to_string()))?;
        if v.len() != 12 {
            return Err(bad(
                i + 1,
                &format!("expected 12 fields, found {}", v.len()),
            ));
        }
        out.push(Sample {
            t: v[0],
            r_p: v[1],
            r_pd: v[2],
            lambda: v[3],
            lambda_d: v[4],
            e_p: v[5],
            force_error: v[6],
            s: v[7],
            v1: v[8],
            v2: v[9],
            u1: v[10],
            u2: v[11],
        });
    }
    Ok(out)
}

/// One line of a figure.
struct Series<'a> {
    label: &'a str,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

/// Writes the three figures into `dir` and returns their paths:
/// `position_error.svg` and `force_error.svg` (with and without the NN, the
/// paper's Figs. 3-4 and 6-7) and `nn_output.svg` (v1 and v2, Figs. 5 and 8).
pub fn plot_figures(
    dir: &Path,
    title: &str,
    with_nn: &[Sample],
    without_nn: &[Sample],
) -> io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let pick = |samples: &[Sample], f: fn(&Sample) -> f64| -> Vec<(f64, f64)> {
        // Every 10th sample is plenty for a 12 s figure and keeps the SVG small.
        samples.iter().step_by(10).map(|s| (s.t, f(s))).collect()
    };
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let figures = [
        (
            "position_error.svg",
            format!("{title}: position error e_p"),
            "e_p [mm]",
            vec![
                Series {
                    label: "with NN",
                    color: blue,
                    points: pick(with_nn, |s| s.e_p * 1e3),
                },
                Series {
                    label: "without NN",
                    color: orange,
                    points: pick(without_nn, |s| s.e_p * 1e3),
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
                    points: pick(with_nn, |s| s.force_error),
                },
                Series {
                    label: "without NN",
                    color: orange,
                    points: pick(without_nn, |s| s.force_error),
                },
            ],
        ),
        (
            "nn_output.svg",
            format!("{title}: NN output v"),
            "v [N m]",
            vec![
                Series {
                    label: "v1",
                    color: blue,
                    points: pick(with_nn, |s| s.v1),
                },
                Series {
                    label: "v2",
                    color: orange,
                    points: pick(with_nn, |s| s.v2),
                },
            ],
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

fn draw(
    path: &Path,
    caption: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), Box<dyn std::error::Error>> {
    let all = series.iter().flat_map(|s| s.points.iter());
    let (mut x_max, mut y_min, mut y_max) = (0.0_f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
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
        .build_cartesian_2d(0.0..x_max.max(1e-9), (y_min - pad)..(y_max + pad))?;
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
