//! What a run leaves behind as text (feature `cli`): the summary tables and
//! the CSV time series.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use nncomp_core::cli::realtime_text;
use nncomp_core::rt::stats::CycleTiming;

use crate::tracking::{Record, Sample, Summary};

/// Header of the CSV time series; one column per [`Sample`] field, SI units.
pub const CSV_HEADER: &str = "t,r_p,r_pd,lambda,lambda_d,e_p,force_error,s,v1,v2,u1,u2,phase";

/// The human-readable summary table.
pub fn summary_table(s: &Summary) -> String {
    let mut out = String::new();
    if let Some(why) = &s.window_empty {
        // No figure over an empty window (a table of zeros read as perfect
        // tracking): say why instead.
        for (name, value) in [
            ("preset", s.preset.clone()),
            ("nn", s.nn.to_string()),
            (
                "duration",
                format!("{} s ({} cycles)", s.duration_s, s.cycles),
            ),
            (
                "error window",
                format!(
                    "[{} s, {} s]: no samples, {why}",
                    s.window_from_s, s.duration_s
                ),
            ),
        ] {
            let _ = writeln!(out, "{name:<22} {value}");
        }
        if s.cycles > 0 {
            let _ = writeln!(
                out,
                "{:<22} {:.3e} m",
                "constraint drift max", s.constraint_drift_max_m
            );
            let _ = writeln!(
                out,
                "{:<22} {:.4e} N",
                "force peak |lambda|", s.force_peak_n
            );
            let _ = writeln!(
                out,
                "{:<22} {} / {}",
                "contacts made / lost", s.contacts_made, s.contacts_lost
            );
        }
        return out;
    }
    let rows: [(&str, String); 14] = [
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
        ("force peak |lambda|", format!("{:.4e} N", s.force_peak_n)),
        (
            "contacts made / lost",
            format!("{} / {}", s.contacts_made, s.contacts_lost),
        ),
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
    if let Some(serde_json::Value::String(e)) = v.get("error") {
        let _ = writeln!(out, "{:<22} {e}", "error");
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
        if let Ok(t) = serde_json::from_value::<CycleTiming>(t.clone()) {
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
            "plant                  {} samples; {} commands applied; rejected {} non-finite, {} over limit, {} stale, {} wrong layout, {} wrong joint count; {} watchdog trips; {} safe-torque samples; {} bridge faults",
            n("samples"),
            n("commands_applied"),
            n("commands_rejected_nonfinite"),
            n("commands_rejected_limit"),
            n("commands_rejected_stale"),
            n("commands_rejected_version"),
            n("commands_rejected_joint_count"),
            n("watchdog_trips"),
            n("safe_torque_cycles"),
            n("bridge_transient_faults")
        );
    }
    out
}

/// The timing percentiles as a small table (us).
pub fn timing_table(t: &CycleTiming) -> String {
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
        "{},{},{},{},{},{},{},{},{},{},{},{},{}",
        s.t,
        s.r_p,
        s.r_pd,
        s.lambda,
        s.lambda_d,
        s.e_p,
        s.force_error,
        s.s,
        s.v1,
        s.v2,
        s.u1,
        s.u2,
        s.phase
    )
}

/// One CSV row of `fields` numbers, the last a phase code: the numbers and
/// the code, or why not.
fn csv_row(line: &str, fields: usize) -> Result<(Vec<f64>, u32), String> {
    let v: Vec<f64> = line
        .split(',')
        .map(|f| f.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    if v.len() != fields {
        return Err(format!("expected {fields} fields, found {}", v.len()));
    }
    let phase = v[fields - 1];
    if !(phase >= 0.0 && phase <= f64::from(u32::MAX) && phase.fract() == 0.0) {
        return Err(format!("phase {phase} is not a phase code"));
    }
    Ok((v, phase as u32))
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
        let (v, phase) = csv_row(line, 13).map_err(|why| bad(i + 1, &why))?;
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
            phase,
        });
    }
    Ok(out)
}

/// Whether records of `joints` joints and `tasks` free coordinates are the
/// five-bar's shape, whose CSV is [`CSV_HEADER`]'s.
fn five_bar_shape(joints: u32, tasks: u32) -> bool {
    joints == 2 && tasks == 1
}

/// The CSV header of any robot's records: [`CSV_HEADER`] for the
/// five-bar's shape (2 joints, 1 free coordinate); otherwise the same
/// columns numbered, one per free coordinate (`r_p1 .. r_pP`, `r_pd*`,
/// `e_p*`, `s*`) and per joint (`v1 .. vN`, `u1 .. uN`):
/// `t,r_p1..,r_pd1..,lambda,lambda_d,e_p1..,force_error,s1..,v1..,u1..,phase`.
pub fn records_csv_header(joints: u32, tasks: u32) -> String {
    if five_bar_shape(joints, tasks) {
        return CSV_HEADER.to_owned();
    }
    let numbered =
        |name: &str, n: u32| -> Vec<String> { (1..=n).map(|i| format!("{name}{i}")).collect() };
    let mut columns = vec!["t".to_owned()];
    columns.extend(numbered("r_p", tasks));
    columns.extend(numbered("r_pd", tasks));
    columns.extend(["lambda".to_owned(), "lambda_d".to_owned()]);
    columns.extend(numbered("e_p", tasks));
    columns.push("force_error".to_owned());
    columns.extend(numbered("s", tasks));
    columns.extend(numbered("v", joints));
    columns.extend(numbered("u", joints));
    columns.push("phase".to_owned());
    columns.join(",")
}

/// Writes one record as a CSV row (the columns of
/// [`records_csv_header`] for its shape).
pub fn write_record_row(w: &mut impl Write, r: &Record) -> io::Result<()> {
    if five_bar_shape(r.joints, r.tasks) {
        return write_csv_row(w, &r.sample());
    }
    let (n, p) = (r.joints as usize, r.tasks as usize);
    let mut row = Vec::with_capacity(4 + 4 * p + 2 * n);
    row.push(r.t);
    row.extend_from_slice(&r.r_p[..p]);
    row.extend_from_slice(&r.r_pd[..p]);
    row.extend([r.lambda, r.lambda_d]);
    row.extend_from_slice(&r.e_p[..p]);
    row.push(r.force_error);
    row.extend_from_slice(&r.s[..p]);
    row.extend_from_slice(&r.v[..n]);
    row.extend_from_slice(&r.u[..n]);
    for v in row {
        write!(w, "{v},")?;
    }
    writeln!(w, "{}", r.phase)
}

/// Writes any robot's records as CSV ([`records_csv_header`]; the
/// five-bar's are [`write_csv`]'s, byte for byte).
pub fn write_records_csv(path: &Path, records: &[Record]) -> io::Result<()> {
    let mut w = io::BufWriter::new(std::fs::File::create(path)?);
    let (joints, tasks) = records.first().map_or((2, 1), |r| (r.joints, r.tasks));
    writeln!(w, "{}", records_csv_header(joints, tasks))?;
    for r in records {
        write_record_row(&mut w, r)?;
    }
    w.flush()
}

/// Reads a CSV of any robot's records ([`write_records_csv`], `nncomp
/// record --csv`): the five-bar's header, or a numbered one whose shape
/// it infers from the `v*` and `r_p*` columns.
pub fn read_records_csv(path: &Path) -> io::Result<Vec<Record>> {
    let text = std::fs::read_to_string(path)?;
    let bad = |line: usize, why: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}:{line}: {why}", path.display()),
        )
    };
    let header = text.lines().next().unwrap_or_default().trim();
    if header == CSV_HEADER {
        let samples = read_csv(path)?;
        return Ok(samples.iter().map(Record::from_sample).collect());
    }
    let count = |prefix: &str| {
        header
            .split(',')
            .filter(|c| {
                c.strip_prefix(prefix)
                    .is_some_and(|i| !i.is_empty() && i.bytes().all(|b| b.is_ascii_digit()))
            })
            .count() as u32
    };
    let (joints, tasks) = (count("v"), count("r_p"));
    let max = nncomp_core::wire::MAX_JOINTS as u32;
    if !(1..=max).contains(&joints)
        || !(1..=max).contains(&tasks)
        || header != records_csv_header(joints, tasks)
    {
        return Err(bad(
            1,
            &format!("expected the header `{CSV_HEADER}` or a robot's numbered one"),
        ));
    }
    let (n, p) = (joints as usize, tasks as usize);
    let fields = 5 + 4 * p + 2 * n;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let (v, phase) = csv_row(line, fields).map_err(|why| bad(i + 1, &why))?;
        let mut r = Record {
            t: v[0],
            joints,
            tasks,
            ..Record::default()
        };
        let mut at = 1;
        let mut take = |slots: &mut [f64], k: usize| {
            slots[..k].copy_from_slice(&v[at..at + k]);
            at += k;
        };
        take(&mut r.r_p, p);
        take(&mut r.r_pd, p);
        let mut pair = [0.0; 2];
        take(&mut pair, 2);
        (r.lambda, r.lambda_d) = (pair[0], pair[1]);
        take(&mut r.e_p, p);
        let mut one = [0.0; 1];
        take(&mut one, 1);
        r.force_error = one[0];
        take(&mut r.s, p);
        take(&mut r.v, n);
        take(&mut r.u, n);
        r.phase = phase;
        out.push(r);
    }
    Ok(out)
}
