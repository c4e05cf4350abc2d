//! What `rollguard replay` writes: the index-over-time plot and a bag with
//! the monitor's output and state beside the original messages.

use std::path::Path;

use rollguard_bag::{BagError, BagMessage, BagTopic, BagWriter};
use rollguard_plot::{Axes, Svg, PALETTE};

use crate::msgs::{Header, Time, Twist, TwistStamped};
use crate::replay::{encode_cdr, intervened, Replay};

/// Topic of the replayed output command in the written bag.
pub const OUT_TOPIC: &str = "/rollguard/replay/cmd_vel_out";
/// Topic of the replayed monitor state in the written bag.
pub const STATE_TOPIC: &str = "/rollguard/replay/state";

/// The rollover index over the bag (now and peak predicted), the proposed
/// and output forward speed, interventions shaded.
pub fn index_svg(title: &str, r: &Replay) -> String {
    let mut svg = Svg::new(820.0, 480.0);
    let t = |ns: i64| (ns - r.start_ns) as f64 * 1e-9;
    let t_end = r.ticks.last().map_or(1.0, |(ns, _)| t(*ns)).max(0.1);
    let top = Axes {
        px: (70.0, 40.0, 700.0, 170.0),
        x: (0.0, t_end),
        y: (0.0, 1.2),
    };
    top.draw(
        &mut svg,
        &format!("{title}: rollover index"),
        "",
        "index",
        8,
        6,
    );
    let v_max = r
        .ticks
        .iter()
        .map(|(_, k)| k.proposed.v_mps.abs().max(k.decision.output.v_mps.abs()))
        .fold(0.1, f64::max);
    let bottom = Axes {
        px: (70.0, 270.0, 700.0, 150.0),
        x: (0.0, t_end),
        y: (-v_max, v_max),
    };
    bottom.draw(
        &mut svg,
        "forward speed: proposed and output",
        "time in bag, s",
        "v, m/s",
        8,
        4,
    );
    for w in r.ticks.windows(2) {
        if intervened(&w[0].1) {
            for ax in [&top, &bottom] {
                ax.shade_x(&mut svg, t(w[0].0), t(w[1].0));
            }
        }
    }
    let series = |ax: &Axes, f: &dyn Fn(&crate::supervisor::Tick) -> f64| -> Vec<(f64, f64)> {
        r.ticks
            .iter()
            .filter(|(_, k)| f(k).is_finite())
            .map(|(ns, k)| (ax.sx(t(*ns)), ax.sy(f(k).clamp(ax.y.0, ax.y.1))))
            .collect()
    };
    svg.polyline(&series(&top, &|k| k.decision.index_now), PALETTE[2], 1.2);
    svg.polyline(&series(&top, &|k| k.decision.peak_index), PALETTE[1], 1.0);
    svg.polyline(&series(&bottom, &|k| k.proposed.v_mps), PALETTE[0], 1.2);
    svg.polyline(
        &series(&bottom, &|k| k.decision.output.v_mps),
        PALETTE[1],
        1.0,
    );
    svg.text(
        780.0,
        52.0,
        "index now (blue), peak predicted (orange), intervening (shaded)",
        10.0,
        "end",
    );
    svg.text(
        780.0,
        282.0,
        "proposed (black), output (orange)",
        10.0,
        "end",
    );
    svg.finish()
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
