//! `nncomp watch --instance NAME`: a live terminal view of a running
//! instance, redrawn a few times a second. It subscribes like a recorder
//! (never publishes, safe overflow: it cannot slow the loop), locally or
//! with `--zenoh` through a relay, and exits on
//! `q`, Esc, Ctrl-C or SIGTERM, restoring the terminal. It draws with
//! ratatui on crossterm, so it works in any terminal, over SSH too.

pub mod model;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;

use crate::recording::source::Source;
use crate::wire::{phase, state_flags, telemetry_flags, JointState, TimingPercentiles};
use model::Dashboard;

/// How often the view redraws.
pub const REDRAW: Duration = Duration::from_millis(250);
/// How often it drains its subscribers between redraws.
const POLL: Duration = Duration::from_millis(5);

fn phase_name(code: u32) -> &'static str {
    match code {
        phase::APPROACH => "APPROACH",
        phase::TRANSFER => "TRANSFER",
        phase::CONTACT => "CONTACT",
        phase::RELEASED => "RELEASED",
        _ => "unknown",
    }
}

/// Runs the view of `instance`, fed by `source`, until the user quits or
/// `stop` is set.
pub fn run(instance: &str, source: &mut dyn Source, stop: &AtomicBool) -> Result<(), String> {
    let mut terminal = ratatui::try_init().map_err(|e| format!("cannot open the terminal: {e}"))?;
    let result = (|| -> Result<(), String> {
        let mut dash = Dashboard::default();
        let started = Instant::now();
        let mut last_sample: Option<Instant> = None;
        let mut next_draw = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let n = source.drain(&mut |s| dash.add(&s))?;
            if n > 0 {
                last_sample = Some(Instant::now());
            }
            if Instant::now() >= next_draw {
                let silent = last_sample.map_or(started.elapsed(), |t| t.elapsed());
                terminal
                    .draw(|f| draw(f, instance, &dash, silent))
                    .map_err(|e| e.to_string())?;
                next_draw = Instant::now() + REDRAW;
            }
            match terminal_input(POLL) {
                // The terminal is gone (an SSH session or a tmux pane closed):
                // stop, rather than spin on its end of file.
                Input::HungUp => break,
                Input::Nothing => {}
                Input::Ready => {
                    while event::poll(Duration::ZERO).map_err(|e| e.to_string())? {
                        if let Event::Key(k) = event::read().map_err(|e| e.to_string())? {
                            if k.kind == KeyEventKind::Press && is_quit(k.code, k.modifiers) {
                                return Ok(());
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    })();
    ratatui::restore();
    result
}

fn is_quit(code: KeyCode, modifiers: KeyModifiers) -> bool {
    let ctrl_c = code == KeyCode::Char('c') && modifiers.contains(KeyModifiers::CONTROL);
    matches!(code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c
}

/// What the terminal has for the view.
enum Input {
    Nothing,
    Ready,
    HungUp,
}

/// Waits up to `timeout` for input on standard input (the terminal
/// crossterm reads), and tells a hung-up terminal from a quiet one.
fn terminal_input(timeout: Duration) -> Input {
    let mut fd = libc::pollfd {
        fd: libc::STDIN_FILENO,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd, for the duration of the call.
    let n = unsafe { libc::poll(&mut fd, 1, timeout.as_millis() as libc::c_int) };
    if n < 0 {
        // EINTR (a signal): the caller looks at its stop flag.
        return Input::Nothing;
    }
    if fd.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
        Input::HungUp
    } else if fd.revents & libc::POLLIN != 0 {
        Input::Ready
    } else {
        Input::Nothing
    }
}

fn percentile_row<'a>(name: &'a str, p: Option<&TimingPercentiles>) -> Row<'a> {
    let cell = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2}"));
    Row::new(vec![
        name.to_owned(),
        cell(p.map(|p| p.p50_us)),
        cell(p.map(|p| p.p99_us)),
        cell(p.map(|p| p.p999_us)),
        cell(p.map(|p| p.max_us)),
    ])
}

fn error_panel(f: &mut Frame, area: Rect, title: &str, now: String, rms: String, bars: &[u64]) {
    let block = Block::bordered().title(title.to_owned());
    let inner = block.inner(area);
    f.render_widget(block, area);
    let [text, spark] = Layout::vertical([Constraint::Length(1), Constraint::Min(1)]).areas(inner);
    f.render_widget(
        Paragraph::new(format!("now {now}   rms (last 1 s) {rms}")),
        text,
    );
    f.render_widget(
        Sparkline::default()
            .data(bars)
            .style(Style::default().fg(Color::Cyan)),
        spark,
    );
}

/// One frame of the view.
fn draw(f: &mut Frame, instance: &str, d: &Dashboard, silent: Duration) {
    let [head, errors, timing, bottom, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(6),
        Constraint::Length(9),
        Constraint::Length(5),
        Constraint::Length(1),
    ])
    .areas(f.area());

    let t = d.telemetry.as_ref();
    let status = if t.is_none() {
        "waiting for telemetry".to_owned()
    } else if silent > Duration::from_secs(1) {
        format!("no new samples for {:.0} s", silent.as_secs_f64())
    } else {
        "live".to_owned()
    };
    let title = format!(
        "nncomp watch  {instance}  phase {}  t {:.3} s  cycles {}  [{status}]",
        t.map_or("-", |t| phase_name(t.phase)),
        t.map_or(0.0, |t| t.time_s),
        d.timing.map_or(d.samples, |w| w.cycles.max(d.samples)),
    );
    f.render_widget(Line::from(title).bold(), head);

    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(errors);
    error_panel(
        f,
        left,
        " position error e_p ",
        t.map_or("-".into(), |t| format!("{:+.3} mm", t.e_p[0] * 1e3)),
        format!("{:.3} mm", d.position_rms() * 1e3),
        &d.position_spark(),
    );
    error_panel(
        f,
        right,
        " force error ",
        t.map_or("-".into(), |t| format!("{:+.3} N", t.force_error_n)),
        format!("{:.3} N", d.force_rms()),
        &d.force_spark(),
    );

    let w = d.timing.as_ref();
    let widths = [
        Constraint::Length(14),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(10),
    ];
    let table = Table::new(
        vec![
            percentile_row("execution", w.map(|w| &w.execution)),
            percentile_row("wake lateness", w.map(|w| &w.wake_lateness)),
            percentile_row("round trip", w.map(|w| &w.round_trip)),
            percentile_row("state age", w.map(|w| &w.state_age)),
            percentile_row("period", w.map(|w| &w.period)),
        ],
        widths,
    )
    .header(Row::new(vec!["us", "p50", "p99", "p99.9", "max"]).bold())
    .block(Block::bordered().title(timing_title(d)));
    f.render_widget(table, timing);

    let nn = t.map_or("-".to_owned(), |t| {
        let state = if t.flags & telemetry_flags::NN_FROZEN != 0 {
            "frozen"
        } else if t.flags & telemetry_flags::NN_ACTIVE != 0 {
            "active"
        } else {
            "off"
        };
        format!("{:.4} ({state})", t.nn_weight_norm)
    });
    let p = &d.plant;
    let lines = vec![
        Line::from(format!(
            "NN weight norm {nn}   contacts lost {}   deadline-missed cycles seen {}",
            t.map_or(0, |t| t.contacts_lost),
            d.deadline_missed
        )),
        Line::from(format!(
            "plant, since watch attached: {} states  in contact {}  watchdog trips {}  rejected {}  saturated {}  held {}  bridge errors {}{}",
            p.states,
            if p.in_contact { "yes" } else { "no" },
            p.watchdog_trips,
            p.commands_rejected,
            p.torque_saturated,
            p.torque_held,
            p.bridge_errors,
            if p.fault { "  FAULT" } else { "" }
        )),
        Line::from(joints_line(d.state.as_ref())),
    ];
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" NN and plant ")),
        bottom,
    );
    f.render_widget(Line::from("q, Esc or Ctrl-C: quit").dim(), help);
}

/// The newest joint state's joint count and wrench (force in N, then
/// moment in N m, on the tool in its frame), when `WRENCH_VALID` says the
/// plant measures one.
fn joints_line(state: Option<&JointState>) -> String {
    let Some(s) = state else {
        return "joints -".to_owned();
    };
    let wrench = if s.flags & state_flags::WRENCH_VALID != 0 {
        let w = &s.wrench;
        format!(
            "{:+.2} {:+.2} {:+.2}  {:+.3} {:+.3} {:+.3}",
            w[0], w[1], w[2], w[3], w[4], w[5]
        )
    } else {
        "not measured".to_owned()
    };
    format!(
        "joints {}   wrench on the tool (N; N m): {wrench}",
        s.joint_count
    )
}

/// The timing block's title: the last window's own counts once two
/// windows have come, before that the run's totals so far, labelled so.
fn timing_title(d: &Dashboard) -> String {
    match (d.window_counts(), d.timing) {
        (Some((misses, skipped, stale)), _) => format!(
            " timing, last window: deadline misses {misses}  skipped periods {skipped}  stale states {stale} "
        ),
        (None, Some(w)) => format!(
            " timing, last window; run so far: deadline misses {}  skipped periods {}  stale states {} ",
            w.deadline_misses, w.skipped_periods, w.states_stale
        ),
        (None, None) => " timing: no window yet ".to_owned(),
    }
}
