//! The terminal screen of `bench top`, drawn from a snapshot and the plot
//! points alone (a test draws it on ratatui's `TestBackend`).

use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Chart, Dataset, GraphType, LegendPosition, Paragraph, Row, Table,
};
use ratatui::Frame;

use crate::watch::stats::{Snapshot, TracePoint, LEGS, WINDOW_S};
use crate::watch::text::{sci, us};
use crate::watch::trace::{self, envelope};

/// What one frame shows.
pub struct View<'a> {
    pub snap: &'a Snapshot,
    pub trace: &'a [TracePoint],
    /// Wall time since `bench top` started, s.
    pub watched_s: f64,
}

pub fn draw(frame: &mut Frame, view: &View) {
    let [head, legs, misses, plots, foot] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Min(6),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    frame.render_widget(Paragraph::new(header(view)), head);
    frame.render_widget(latency_table(view.snap), legs);
    frame.render_widget(health(view.snap), misses);
    draw_plots(frame, plots, view.trace);
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            " q".bold(),
            " quits · figures from the wire (plant-state, telemetry), the loop's clock".into(),
        ]))
        .style(Style::default().fg(Color::DarkGray)),
        foot,
    );
}

fn header(view: &View) -> Line<'static> {
    let s = view.snap;
    let state = match (s.loop_seen, s.last_seq) {
        (true, Some(_)) if s.warmup => Span::styled("warm-up", Style::default().fg(Color::Yellow)),
        (true, Some(_)) => Span::styled("running", Style::default().fg(Color::Green)),
        (true, None) => Span::styled("plant up, no cycle yet", Style::default().fg(Color::Yellow)),
        (false, Some(_)) => Span::styled("loop gone (waiting)", Style::default().fg(Color::Red)),
        (false, None) => Span::styled("no loop (waiting)", Style::default().fg(Color::Red)),
    };
    Line::from(vec![
        Span::styled(" bench top ", Style::default().add_modifier(Modifier::BOLD)),
        format!("{} · ", s.prefix).into(),
        state,
        format!(
            " · {} Hz · seq {} · {} cycles seen, {} lost · watched {:.0} s",
            s.rate_hz.map_or_else(|| "-".into(), |r| format!("{r:.1}")),
            s.last_seq.map_or_else(|| "-".into(), |q| q.to_string()),
            s.cycles,
            s.lost,
            view.watched_s
        )
        .into(),
    ])
}

fn latency_table(s: &Snapshot) -> Table<'static> {
    let rows = LEGS.iter().map(|leg| {
        let (w, a) = (
            s.latency_ns.window.get(*leg).copied().unwrap_or_default(),
            s.latency_ns
                .since_join
                .get(*leg)
                .copied()
                .unwrap_or_default(),
        );
        Row::new(vec![
            leg.label().to_string(),
            us(w.p50),
            us(w.p99),
            us(w.p999),
            us(w.max),
            us(a.p50),
            us(a.p99),
            us(a.p999),
            us(a.max),
        ])
    });
    let header = Row::new(vec![
        "leg (µs)",
        "p50",
        "p99",
        "p99.9",
        "max",
        "p50",
        "p99",
        "p99.9",
        "max",
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    let mut widths = vec![Constraint::Length(17)];
    widths.extend([Constraint::Length(8); 8]);
    Table::new(rows, widths)
        .header(header)
        .block(Block::bordered().title(format!(
            " latency: last {WINDOW_S} s ({:.1} s seen) | since joined ",
            s.window_s
        )))
}

fn health(s: &Snapshot) -> Paragraph<'static> {
    let m = &s.misses;
    // The causes that occurred: all six and `unclassified` do not fit 80 columns.
    let causes: Vec<String> = m
        .by_cause
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| format!("{c} {n}"))
        .collect();
    let causes = if causes.is_empty() {
        "none".to_string()
    } else {
        causes.join(" · ")
    };
    let miss_style = if m.total > 0 {
        Style::default().fg(Color::Red)
    } else {
        Style::default().fg(Color::Green)
    };
    let watchdog = if s.watchdog.safe {
        Span::styled("SAFE", Style::default().fg(Color::Red).bold())
    } else {
        Span::styled("normal", Style::default().fg(Color::Green))
    };
    let theta = s.theta.map_or_else(
        || "-".into(),
        |t| {
            let v: Vec<String> = t.iter().map(|x| sci(Some(*x))).collect();
            format!("[{}]", v.join(", "))
        },
    );
    let t = &s.tracking;
    let lines = vec![
        Line::from(vec![
            Span::styled(format!("misses {}", m.total), miss_style),
            format!(
                "   last s {}   longest run {}   run now {}   STEAL seconds {}",
                m.last_s, m.longest_run, m.current_run, s.steal_seconds
            )
            .into(),
        ]),
        Line::from(format!("causes {causes}")),
        Line::from(vec![
            "watchdog ".into(),
            watchdog,
            format!("   safe entries {}", s.watchdog.safe_entries).into(),
        ]),
        Line::from(format!(
            "y − yr {} rad (window rms {}, max {})  θ {}  η {}",
            sci(t.error),
            sci(t.rms),
            sci(t.max_abs),
            theta,
            sci(s.eta)
        )),
    ];
    Paragraph::new(lines).block(Block::bordered().title(" misses, watchdog, tracking "))
}

fn draw_plots(frame: &mut Frame, area: Rect, trace: &[TracePoint]) {
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(60), Constraint::Percentage(40)]).areas(area);
    // A braille cell is 2 dots wide: more points than that are drawn for nothing.
    let (wl, wr) = (usize::from(left.width), usize::from(right.width));
    let y = envelope(trace, wl, |p| p.y);
    let yr = envelope(trace, wl, |p| p.yr);
    let u = envelope(trace, wr, |p| p.u);
    let line = |name: &'static str, data, color| {
        Dataset::default()
            .name(name)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(color))
            .data(data)
    };
    frame.render_widget(
        chart(
            vec![line("yr", &yr, Color::DarkGray), line("y", &y, Color::Cyan)],
            " y = q2 against yr (rad), last 10 s ",
            trace,
            &[&y, &yr],
        ),
        left,
    );
    frame.render_widget(
        chart(
            vec![line("u", &u, Color::Magenta)],
            " u (N·m) ",
            trace,
            &[&u],
        ),
        right,
    );
}

fn chart<'a>(
    sets: Vec<Dataset<'a>>,
    title: &'a str,
    trace: &[TracePoint],
    series: &[&[(f64, f64)]],
) -> Chart<'a> {
    let (t0, t1) = trace::time_span(trace);
    let (lo, hi) = trace::value_range(series);
    // A legend only where two lines need telling apart.
    let legend = (sets.len() > 1).then_some(LegendPosition::TopLeft);
    Chart::new(sets)
        .legend_position(legend)
        .block(Block::bordered().title(title))
        .x_axis(
            Axis::default()
                .bounds([t0, t1])
                .labels([format!("{t0:.1} s"), format!("{t1:.1} s")])
                .style(Style::default().fg(Color::DarkGray)),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels([format!("{lo:.2}"), format!("{hi:.2}")])
                .style(Style::default().fg(Color::DarkGray)),
        )
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::msg::{flags, MissCause, PlantState, Telemetry};
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    use crate::watch::stats::Stats;

    /// The screen shows every figure it promises, on an 100×30 terminal.
    #[test]
    fn the_screen_names_each_figure() {
        let mut st = Stats::new();
        for seq in 0..3_000u64 {
            let t = 5_000_000_000 + seq * 1_000_000;
            let missed = seq % 500 == 7;
            let s = PlantState {
                seq,
                t_sample_ns: t,
                t_torque_ns: if missed { 0 } else { t + 20_000 },
                sim_time: seq as f64 * 1e-3,
                x: [0.0, 0.0, (seq as f64 * 1e-3).sin(), 0.0],
                u: (seq as f64 * 1e-2).cos(),
                flags: if missed {
                    flags::MISS | MissCause::NoAnswer.bits()
                } else {
                    0
                },
                miss_run: u32::from(missed),
            };
            st.telemetry(&Telemetry {
                seq,
                t_recv_ns: t + 5_000,
                t_send_ns: t + 9_000,
                yr: (seq as f64 * 1e-3).sin() + 0.01,
                compute_ns: 4_000,
                ..Default::default()
            });
            st.state(&s);
        }
        let snap = st.snapshot("shown", true, 3.0);
        let trace: Vec<TracePoint> = st.trace().copied().collect();
        let mut term = Terminal::new(TestBackend::new(100, 30)).unwrap();
        term.draw(|f| {
            draw(
                f,
                &View {
                    snap: &snap,
                    trace: &trace,
                    watched_s: 3.0,
                },
            )
        })
        .unwrap();
        let text: String = term
            .backend()
            .buffer()
            .content()
            .iter()
            .map(|c| c.symbol())
            .collect();
        for needle in [
            "shown",
            "running",
            "1000.0 Hz",
            "round trip",
            "controller→plant",
            "misses 6",
            "no_answer 6",
            "safe entries 0",
            "y − yr",
            "u (N·m)",
            "q quits",
        ] {
            assert!(
                text.contains(needle),
                "no '{needle}' on the screen:\n{text}"
            );
        }
    }
}
