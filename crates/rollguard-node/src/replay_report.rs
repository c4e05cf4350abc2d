//! What `rollguard replay` writes: the index-over-time plot and a bag with
//! the monitor's output and state beside the original messages.

use std::path::Path;

use rollguard_bag::{BagError, BagMessage, BagTopic, BagWriter};
use rollguard_plot::{
    okabe_ito, Axis, Figure, LineStyle, Panel, PlotError, GREY, INTERVENTION, INTERVENTION_OPACITY,
};

use crate::msgs::{Header, Time, Twist, TwistStamped};
use crate::replay::{encode_cdr, intervened, Replay};

/// Topic of the replayed output command in the written bag.
pub const OUT_TOPIC: &str = "/rollguard/replay/cmd_vel_out";
/// Topic of the replayed monitor state in the written bag.
pub const STATE_TOPIC: &str = "/rollguard/replay/state";

/// Plot time: log time from the first message, s, with the silent part of
/// every gap (after the stale horizon, until the next message) cut down to
/// a narrow band, so that an hour without messages does not squeeze the
/// replayed seconds into a line.
struct Timeline {
    start_ns: i64,
    /// Cut stretches, ns: (from, to).
    cuts: Vec<(i64, i64)>,
    /// Plot width of one cut, s.
    cut_width_s: f64,
}

impl Timeline {
    fn new(r: &Replay) -> Self {
        let cuts: Vec<(i64, i64)> = r
            .gaps
            .iter()
            .map(|g| {
                let from = g.start_ns.saturating_add(r.stale_horizon_ns);
                (from.min(g.end_ns), g.end_ns)
            })
            .collect();
        let end_ns = r.ticks.last().map_or(r.start_ns, |(t, _)| *t);
        let cut_s: f64 = cuts.iter().map(|(a, b)| (b - a) as f64 * 1e-9).sum();
        let kept_s = (end_ns - r.start_ns) as f64 * 1e-9 - cut_s;
        Self {
            start_ns: r.start_ns,
            cuts,
            cut_width_s: (0.03 * kept_s).max(0.05),
        }
    }

    /// Plot time of log time `ns`.
    fn x(&self, ns: i64) -> f64 {
        let mut removed = 0.0;
        for &(a, b) in &self.cuts {
            let len = (b - a) as f64 * 1e-9;
            if ns >= b {
                removed += len - self.cut_width_s;
            } else if ns > a {
                let into = (ns - a) as f64 * 1e-9 / len.max(1e-12);
                return (a - self.start_ns) as f64 * 1e-9 - removed + into * self.cut_width_s;
            }
        }
        (ns - self.start_ns) as f64 * 1e-9 - removed
    }

    /// Index of the stretch between cuts that `ns` is in.
    fn segment(&self, ns: i64) -> usize {
        self.cuts.iter().filter(|(_, b)| ns >= *b).count()
    }
}

fn time_label(s: f64) -> String {
    if s.abs() >= 100.0 {
        format!("{s:.0}")
    } else {
        format!("{s:.1}")
    }
}

impl Timeline {
    /// Plot time of `s` seconds of log time from the first message.
    fn x_of_log_s(&self, s: f64) -> f64 {
        self.x(self.start_ns.saturating_add((s * 1e9) as i64))
    }

    /// Round ticks in log time for each stretch between cuts, placed at
    /// their plot time: about ten over the whole axis, shared by the
    /// stretches by width, none closer than `min_gap` of plot time to the
    /// one before.
    fn ticks(&self, t_end: f64, end_ns: i64) -> Vec<(f64, String)> {
        let mut bounds = vec![self.start_ns];
        for &(a, b) in &self.cuts {
            bounds.push(a);
            bounds.push(b);
        }
        bounds.push(end_ns.max(self.start_ns));
        let min_gap = 0.06 * t_end;
        let mut out: Vec<(f64, String)> = Vec::new();
        for w in bounds.chunks(2) {
            let [a, b] = *w else { continue };
            let la = (a - self.start_ns) as f64 * 1e-9;
            let lb = (b - self.start_ns) as f64 * 1e-9;
            let share = (self.x(b) - self.x(a)) / t_end.max(1e-12);
            let n = ((share * 10.0).round() as usize).max(2);
            let (ticks, decimals) = rollguard_plot::nice_ticks(la, lb, n, 0.0);
            for l in ticks {
                let x = self.x_of_log_s(l);
                if out.last().is_some_and(|(px, _)| x - px < min_gap) {
                    continue;
                }
                out.push((x, rollguard_plot::tick_label(l, decimals)));
            }
        }
        out
    }
}

/// One component of a twist (v or ω).
type Component = dyn Fn(&rollguard_core::Twist) -> f64;

/// The rollover index over the bag (now and peak predicted, against the
/// monitor's `rho_max`), and the forward speed and turn rate (proposed,
/// output and, where the bag has odometry, measured), interventions
/// shaded. Gaps in the log are cut to a grey band labelled with their
/// length.
pub fn index_svg(title: &str, r: &Replay, rho_max: f64) -> Result<String, PlotError> {
    let tl = Timeline::new(r);
    let end_ns = r.ticks.last().map_or(r.start_ns, |(ns, _)| *ns);
    let t_end = tl.x(end_ns).max(0.1);
    let xlabel = if tl.cuts.is_empty() {
        "time in bag, s".to_string()
    } else {
        format!(
            "time in bag, s ({} gap{} without messages cut to a grey band)",
            tl.cuts.len(),
            if tl.cuts.len() == 1 { "" } else { "s" }
        )
    };
    let x_axis = Axis::new(&xlabel, 0.0, t_end).custom(tl.ticks(t_end, end_ns));
    // Interventions, one band per run of intervening ticks.
    let mut run: Option<(f64, f64)> = None;
    let mut bands = Vec::new();
    for w in r.ticks.windows(2) {
        if intervened(&w[0].1) {
            let (a, b) = (tl.x(w[0].0), tl.x(w[1].0));
            run = Some(run.map_or((a, b), |(s, _)| (s, b)));
        } else if let Some(band) = run.take() {
            bands.push(band);
        }
    }
    bands.extend(run);
    let bands: Vec<(f64, f64, String)> = bands
        .into_iter()
        .map(|(a, b)| (a, b, String::new()))
        .collect();
    let gaps: Vec<(f64, f64, String)> = r
        .gaps
        .iter()
        .zip(&tl.cuts)
        .map(|(g, &(a, b))| {
            (
                tl.x(a),
                tl.x(b),
                format!("gap {} s", time_label(g.length_s())),
            )
        })
        .collect();
    let no_notes: Vec<(f64, f64, String)> = gaps
        .iter()
        .map(|(a, b, _)| (*a, *b, String::new()))
        .collect();
    // Series, broken at the gaps.
    let series = |f: &dyn Fn(&crate::supervisor::Tick) -> f64| -> Vec<Vec<(f64, f64)>> {
        let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new(); tl.cuts.len() + 1];
        for (ns, k) in r.ticks.iter().filter(|(_, k)| f(k).is_finite()) {
            out[tl.segment(*ns)].push((tl.x(*ns), f(k)));
        }
        out
    };
    let measured = |f: &dyn Fn(&rollguard_core::Twist) -> f64| -> Vec<Vec<(f64, f64)>> {
        let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new(); tl.cuts.len() + 1];
        for (ns, m) in r.measured.iter().filter(|(ns, _)| *ns <= end_ns) {
            out[tl.segment(*ns)].push((tl.x(*ns), f(m)));
        }
        out
    };
    let range = |f: &dyn Fn(&crate::supervisor::Tick) -> f64,
                 g: &dyn Fn(&rollguard_core::Twist) -> f64| {
        r.ticks
            .iter()
            .map(|(_, k)| f(k).abs())
            .chain(r.measured.iter().map(|(_, m)| g(m).abs()))
            .filter(|v| v.is_finite())
            .fold(0.1, f64::max)
            * 1.1
    };

    let mut index = Panel::new(
        &format!("{title}: rollover index"),
        x_axis.clone(),
        Axis::new("rollover index", 0.0, 1.2f64.max(rho_max * 1.2)),
    );
    index
        .bands("intervening", INTERVENTION, INTERVENTION_OPACITY, &bands)
        .bands("", GREY, 0.35, &gaps)
        .line_segments(
            "peak predicted (proposed command)",
            LineStyle::solid(okabe_ito::ORANGE).width(1),
            series(&|k| k.decision.peak_index),
        )
        .line_segments(
            "index now",
            LineStyle::solid(okabe_ito::BLUE),
            series(&|k| k.decision.index_now),
        )
        .hline(
            &format!("ρ_max {} (the monitor's limit)", short(rho_max)),
            LineStyle::dashed(okabe_ito::BLACK).width(1),
            rho_max,
        );

    let mut panels = vec![index];
    let v_of = |t: &rollguard_core::Twist| t.v_mps;
    let w_of = |t: &rollguard_core::Twist| t.w_radps;
    let components: [(&str, &str, &Component); 2] = [
        ("forward speed", "v, m/s", &v_of),
        ("turn rate", "ω, rad/s", &w_of),
    ];
    for (what, unit, f) in components {
        let top = range(
            &|k| f(&k.proposed).abs().max(f(&k.decision.output).abs()),
            f,
        );
        let mut p = Panel::new(
            &format!("{what}: proposed, output and measured"),
            x_axis.clone(),
            Axis::new(unit, -top, top),
        );
        p.bands("intervening", INTERVENTION, INTERVENTION_OPACITY, &bands)
            .bands("", GREY, 0.35, &no_notes);
        let m = measured(f);
        if m.iter().any(|s| !s.is_empty()) {
            p.line_segments(
                "measured (odometry)",
                LineStyle::solid(okabe_ito::SKY_BLUE).width(1),
                m,
            );
        }
        p.line_segments(
            "proposed",
            LineStyle::solid(okabe_ito::BLACK),
            series(&|k| f(&k.proposed)),
        )
        .line_segments(
            "output",
            LineStyle::dashed(okabe_ito::VERMILION),
            series(&|k| f(&k.decision.output)),
        );
        panels.push(p);
    }
    let mut fig = Figure::new(1, (860, 270));
    for p in panels {
        fig.push(p);
    }
    fig.to_svg()
}

/// A number written short: at most three decimals, no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Writes `path`: every original message with its original schema, then
/// the replayed output command and state at each tick.
pub fn write_bag(
    path: &Path,
    messages: &[BagMessage],
    topics: &[BagTopic],
    r: &Replay,
) -> Result<usize, BagError> {
    let mut bag = BagWriter::create(path)?;
    for t in topics {
        if t.topic != OUT_TOPIC && t.topic != STATE_TOPIC {
            bag.add_topic_with_schema(&t.topic, &t.type_name, &t.definition)?;
        }
    }
    bag.add_topic(OUT_TOPIC, &rollguard_bag::msgs::twist_stamped_type())?;
    bag.add_topic(STATE_TOPIC, &rollguard_bag::msgs::monitor_state_type())?;
    let mut n = 0;
    let mut originals: Vec<&BagMessage> = messages
        .iter()
        .filter(|m| m.topic != OUT_TOPIC && m.topic != STATE_TOPIC)
        .collect();
    originals.sort_by_key(|m| m.log_time_ns);
    let mut ticks = r.ticks.iter().peekable();
    let write_tick = |bag: &mut BagWriter, ns: i64, k: &crate::supervisor::Tick| {
        let stamp = Time::from_ns(ns);
        let log_ns = ns.max(0) as u64;
        let mut written = 0;
        if let Some(out) = k.publish {
            let msg = TwistStamped {
                header: Header {
                    stamp,
                    frame_id: String::new(),
                },
                twist: Twist::planar(out.v_mps, out.w_radps),
            };
            if let Some(data) = encode_cdr(&msg) {
                bag.write_ns(OUT_TOPIC, log_ns, &data)?;
                written += 1;
            }
        }
        if let Some(data) = encode_cdr(&crate::dds::state_msg(k, stamp)) {
            bag.write_ns(STATE_TOPIC, log_ns, &data)?;
            written += 1;
        }
        Ok::<usize, BagError>(written)
    };
    for m in originals {
        while let Some((ns, k)) = ticks.next_if(|(ns, _)| *ns < m.log_time_ns as i64) {
            n += write_tick(&mut bag, *ns, k)?;
        }
        bag.write_ns(&m.topic, m.log_time_ns, &m.data)?;
        n += 1;
    }
    for (ns, k) in ticks {
        n += write_tick(&mut bag, *ns, k)?;
    }
    bag.finish()?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::Gap;
    use rollguard_plot::inspect::{axis_ticks, count_text, polylines, round_ticks, texts};

    fn replay_with_gap() -> Replay {
        // Ticks every 20 ms over [0, 1] s and [3601, 3602] s; one gap.
        let tick = crate::supervisor::Supervisor::new(
            rollguard_core::presets::husky(),
            rollguard_core::Settings::default(),
            &rollguard_config::NodeSettings::default(),
            0,
        )
        .unwrap()
        .tick(crate::supervisor::Now::same(0));
        let mut ticks = Vec::new();
        for k in 0..=50i64 {
            ticks.push((k * 20_000_000, tick));
            ticks.push((3_601_000_000_000 + k * 20_000_000, tick));
        }
        ticks.sort_by_key(|(t, _)| *t);
        Replay {
            ticks,
            counters: Default::default(),
            start_ns: 0,
            topics: Default::default(),
            gaps: vec![Gap {
                start_ns: 480_000_000,
                end_ns: 3_601_000_000_000,
                skipped_ticks: 180_000,
            }],
            measured: Vec::new(),
            stale_horizon_ns: 520_000_000,
            unplayable_log_times: 0,
        }
    }

    #[test]
    fn the_plot_cuts_a_gap_to_a_band_and_labels_times_in_log_time() {
        let r = replay_with_gap();
        let tl = Timeline::new(&r);
        // 2 s of ticks kept, the hour cut to 3 % of that.
        let end = tl.x(r.ticks.last().unwrap().0);
        assert!((end - 2.06).abs() < 1e-6, "{end}");
        assert!((tl.x(1_000_000_000) - 1.0).abs() < 1e-9);
        // Log time 3601.44 s is plot time 1.5 s (the hour less the band).
        assert!((tl.x_of_log_s(3601.44) - 1.5).abs() < 1e-6);
        let svg = index_svg("t", &r, 0.8).unwrap();
        assert_eq!(
            count_text(&svg, "gap 3601 s") + count_text(&svg, "gap 3600 s"),
            1
        );
        // Bounded by ticks: a few hundred bytes a tick, not a point per 20 ms
        // of the hour.
        assert!(svg.len() < 60_000, "{} bytes", svg.len());
        // No line bridges the gap: ticks are 20 ms (8 px) apart within a
        // stretch, the cut band is 3 % of the width (about 23 px).
        let lines: Vec<_> = polylines(&svg)
            .into_iter()
            .filter(|l| l.points.len() > 2)
            .collect();
        assert!(lines.len() >= 4, "{lines:?}");
        for l in &lines {
            for w in l.points.windows(2) {
                assert!(
                    (w[1].0 - w[0].0).abs() < 15,
                    "{:?} bridges the gap",
                    l.points
                );
            }
        }
        // Time ticks are round in log time on both sides of the cut.
        let labels: Vec<f64> = texts(&svg)
            .iter()
            .filter(|t| t.anchor == "middle" && !t.rotated)
            .filter_map(|t| t.content.parse().ok())
            .collect();
        assert!(labels.contains(&0.0) && labels.contains(&1.0), "{labels:?}");
        assert!(labels.iter().any(|l| *l >= 3601.0), "{labels:?}");
        for l in &labels {
            assert!((l * 10.0 - (l * 10.0).round()).abs() < 1e-9, "{l}");
        }
    }

    #[test]
    fn the_replay_plot_shows_the_turn_rate_measured_state_and_rho_max() {
        let mut r = replay_with_gap();
        r.gaps.clear();
        r.ticks.truncate(40);
        r.measured = r
            .ticks
            .iter()
            .map(|(ns, _)| {
                (
                    *ns,
                    rollguard_core::Twist {
                        v_mps: 0.5,
                        w_radps: -0.3,
                    },
                )
            })
            .collect();
        let svg = index_svg("t", &r, 0.7).unwrap();
        for label in [
            "ω, rad/s",
            "v, m/s",
            "turn rate: proposed, output and measured",
            "ρ_max 0.7 (the monitor's limit)",
            "index now",
        ] {
            assert_eq!(count_text(&svg, label), 1, "{label}");
        }
        // Measured and proposed (solid) in each of v and ω.
        let lines = polylines(&svg);
        for colour in ["#56B4E9", "#000000"] {
            let n = lines
                .iter()
                .filter(|l| l.stroke == colour && l.points.len() > 2)
                .count();
            assert_eq!(n, 2, "{colour}");
        }
        // One legend entry in each of the v and ω panels.
        assert_eq!(count_text(&svg, "measured (odometry)"), 2);
        for axis in axis_ticks(&svg) {
            assert!(round_ticks(&axis), "{axis:?}");
        }
    }
}
