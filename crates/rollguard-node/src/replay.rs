//! Offline replay: a recorded ROS 2 bag run through the node's
//! [`Supervisor`] as if rollguard had been in the loop. Messages are fed in
//! log-time order with their log time as the arrival time; the supervisor
//! ticks on every new command and on the node's timer, exactly as
//! [`crate::dds::run`] does, so what replay reports is what the node would
//! have published. There is one tick per tick time: messages logged at the
//! same instant are fed together before it.
//!
//! A gap in the log (no message on any replayed topic) is replayed as a
//! gap: the timer ticks on until every input's timeout plus one tick has
//! passed, so the fail-safe shows, then no tick is made until the next
//! message ([`Gap`]). Ticks are therefore bounded by the messages, not by
//! log time: at most 1 + (longest timeout + one period) × rate per message
//! (27 at the default 0.5 s, 50 Hz), whatever the times in the bag.
//!
//! Payloads are decoded with the same serde message types the node uses on
//! DDS ([`crate::msgs`]), through rustdds's CDR codec.

use rollguard_bag::BagMessage;
use rollguard_config::NodeSettings;
use rollguard_core::{Action, Platform, Settings, SetupError};
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::dds::resolve_topic;
use crate::msgs::{Imu, Odometry, Twist, TwistStamped};
use crate::supervisor::{Input, Now, Supervisor, Tick};

/// Why a bag cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The monitor could not be built.
    #[error("monitor setup: {0}")]
    Setup(SetupError),
    /// A needed topic is not in the bag.
    #[error("the bag has no `{topic}` ({what}); topics in it: {found}")]
    MissingTopic {
        /// The topic looked for.
        topic: String,
        /// What it carries.
        what: &'static str,
        /// What the bag has.
        found: String,
    },
    /// A topic has a type replay cannot read.
    #[error("`{topic}` is `{found}`, expected {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// Expected types.
        expected: &'static str,
        /// The type in the bag.
        found: String,
    },
}

/// CDR with its 4-byte encapsulation header (rosbag2 stores it, DDS sends
/// it), little- or big-endian.
pub fn decode_cdr<T: DeserializeOwned>(data: &[u8]) -> Option<T> {
    use ros2_client::rustdds::cdr_encoding::from_bytes;
    if data.len() < 4 || data[0] != 0 {
        return None;
    }
    let body = &data[4..];
    let r = match data[1] {
        0x01 => from_bytes::<T, byteorder::LittleEndian>(body),
        0x00 => from_bytes::<T, byteorder::BigEndian>(body),
        _ => return None,
    };
    r.ok().map(|(v, _)| v)
}

/// Little-endian CDR with its encapsulation header, as rosbag2 stores it.
pub fn encode_cdr<T: Serialize>(value: &T) -> Option<Vec<u8>> {
    use ros2_client::rustdds::cdr_encoding::to_vec;
    let body = to_vec::<T, byteorder::LittleEndian>(value).ok()?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&body);
    Some(out)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum CmdKind {
    Stamped,
    Plain,
}

/// What replay found.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Every tick: its time (bag log time, ns) and outcome.
    pub ticks: Vec<(i64, Tick)>,
    /// Message counts per input.
    pub counters: crate::supervisor::Counters,
    /// Log time of the first message, ns.
    pub start_ns: i64,
    /// The resolved topic names used: command, odometry, IMU.
    pub topics: [String; 3],
    /// The gaps in the log, in order.
    pub gaps: Vec<Gap>,
    /// The measured twist of every decoded odometry message, at its log
    /// time (ns), in order: what the plot shows as "measured".
    pub measured: Vec<(i64, rollguard_core::Twist)>,
    /// How long the timer ticks on after the last message before a gap, ns:
    /// the longest input timeout (or `max_state_age_s`) plus one period.
    pub stale_horizon_ns: i64,
    /// Messages on the replayed topics whose log time is past what the
    /// supervisor's clock holds (i64 ns, the year 2262), skipped.
    pub unplayable_log_times: usize,
}

/// A stretch of log time without any message on the replayed topics in
/// which replay stopped ticking: from the last message before it until the
/// next, the timer ticked on for [`Replay::stale_horizon_ns`] and then made
/// no ticks until the next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// Log time of the last message before it, ns.
    pub start_ns: i64,
    /// Log time of the first message after it, ns.
    pub end_ns: i64,
    /// Timer ticks not made in it.
    pub skipped_ticks: u64,
}

impl Gap {
    /// Its length, s.
    pub fn length_s(&self) -> f64 {
        (self.end_ns - self.start_ns) as f64 * 1e-9
    }
}

/// A stretch of ticks in which the output differed from the proposal, or an
/// input had failed.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Start, s from the bag's first message.
    pub start_s: f64,
    /// End (the last intervening tick), s.
    pub end_s: f64,
    /// The strongest action in it (brake over limit).
    pub action: Action,
    /// The reason code of its first tick.
    pub reason_code: &'static str,
    /// The reason of its first tick, in words.
    pub reason: String,
    /// The largest predicted peak index in it.
    pub peak_index_max: f64,
    /// Ticks in it.
    pub ticks: usize,
}

/// Whether a tick intervened: anything but an unchanged pass of a valid
/// command.
pub fn intervened(t: &Tick) -> bool {
    t.fault
        .is_some_and(|f| !matches!(f, crate::supervisor::InputFault::Missing(Input::Command)))
        || t.decision.action != Action::Pass
}

impl Replay {
    /// Intervention episodes; ticks closer than `gap_s` join one episode.
    pub fn episodes(&self, gap_s: f64) -> Vec<Episode> {
        let mut out: Vec<Episode> = Vec::new();
        let mut last_end_ns: Option<i64> = None;
        for (t_ns, tick) in &self.ticks {
            if !intervened(tick) {
                continue;
            }
            let t_s = (t_ns - self.start_ns) as f64 * 1e-9;
            let peak = if tick.decision.peak_index.is_finite() {
                tick.decision.peak_index
            } else {
                0.0
            };
            let joins = last_end_ns.is_some_and(|e| (t_ns - e) as f64 * 1e-9 <= gap_s);
            match out.last_mut() {
                Some(ep) if joins => {
                    ep.end_s = t_s;
                    ep.ticks += 1;
                    ep.peak_index_max = ep.peak_index_max.max(peak);
                    if tick.decision.action == Action::Brake {
                        ep.action = Action::Brake;
                    }
                }
                _ => out.push(Episode {
                    start_s: t_s,
                    end_s: t_s,
                    action: tick.decision.action,
                    reason_code: tick.reason_code(),
                    reason: tick.reason_text(),
                    peak_index_max: peak,
                    ticks: 1,
                }),
            }
            last_end_ns = Some(*t_ns);
        }
        out
    }

    /// Fraction of ticks that intervened.
    pub fn intervention_fraction(&self) -> f64 {
        let n = self.ticks.iter().filter(|(_, t)| intervened(t)).count();
        n as f64 / self.ticks.len().max(1) as f64
    }
}

fn topic_type<'a>(messages: &'a [BagMessage], topic: &str) -> Option<&'a str> {
    messages
        .iter()
        .find(|m| m.topic == topic)
        .map(|m| m.type_name.as_str())
}

/// Replays `messages` (any order; sorted here by log time).
pub fn replay(
    messages: &[BagMessage],
    platform: Platform,
    settings: Settings,
    node: &NodeSettings,
) -> Result<Replay, ReplayError> {
    let ns = &node.namespace;
    let topics = [
        resolve_topic(ns, &node.topics.cmd_in),
        resolve_topic(ns, &node.topics.odom),
        resolve_topic(ns, &node.topics.imu),
    ];
    let found = || {
        let mut t: Vec<&str> = messages.iter().map(|m| m.topic.as_str()).collect();
        t.sort_unstable();
        t.dedup();
        t.join(", ")
    };
    let need = |topic: &str, what: &'static str| {
        topic_type(messages, topic).ok_or_else(|| ReplayError::MissingTopic {
            topic: topic.to_string(),
            what,
            found: found(),
        })
    };
    let cmd_kind = match need(&topics[0], "commands")? {
        "geometry_msgs/msg/TwistStamped" => CmdKind::Stamped,
        "geometry_msgs/msg/Twist" => CmdKind::Plain,
        other => {
            return Err(ReplayError::WrongType {
                topic: topics[0].clone(),
                expected: "geometry_msgs/msg/TwistStamped or geometry_msgs/msg/Twist",
                found: other.to_string(),
            })
        }
    };
    for (topic, what, ty) in [
        (&topics[1], "odometry", "nav_msgs/msg/Odometry"),
        (&topics[2], "IMU", "sensor_msgs/msg/Imu"),
    ] {
        let found_ty = need(topic, what)?;
        if found_ty != ty {
            return Err(ReplayError::WrongType {
                topic: topic.clone(),
                expected: ty,
                found: found_ty.to_string(),
            });
        }
    }
    // Log times past i64 ns cannot be on the supervisor's clock.
    let mut unplayable_log_times = 0;
    let mut msgs: Vec<(i64, &BagMessage)> = Vec::new();
    for m in messages.iter().filter(|m| topics.contains(&m.topic)) {
        match i64::try_from(m.log_time_ns) {
            Ok(t) => msgs.push((t, m)),
            Err(_) => unplayable_log_times += 1,
        }
    }
    // Measurements before a command logged at the same instant, so that the
    // command is judged on them (as a node that received them first would).
    msgs.sort_by_key(|(t, m)| (*t, m.topic == topics[0]));
    let start_ns = msgs.first().map_or(0, |(t, _)| *t);
    let mut sup =
        Supervisor::new(platform, settings, node, start_ns).map_err(ReplayError::Setup)?;
    let period_ns = ((1e9 / node.rate_hz).round() as i64).max(1);
    let stale_horizon_ns = stale_horizon_ns(&settings, node, period_ns);
    let mut next_tick = start_ns.saturating_add(period_ns);
    let mut last_ns = start_ns;
    let mut ticks = Vec::new();
    let mut gaps = Vec::new();
    let mut measured = Vec::new();
    let stamp = |t: crate::msgs::Time| (!t.is_zero()).then(|| t.to_ns());
    let mut i = 0;
    while let Some(&(t, _)) = msgs.get(i) {
        // The timer, strictly before this instant, until the inputs are stale.
        let stale_at = last_ns.saturating_add(stale_horizon_ns);
        while next_tick < t && next_tick <= stale_at {
            ticks.push((next_tick, sup.tick(Now::same(next_tick))));
            next_tick = next_tick.saturating_add(period_ns);
        }
        if next_tick < t {
            // A gap: resume on the timer's grid at or after this message.
            let behind = t.abs_diff(next_tick);
            let skipped_ticks = behind.div_ceil(period_ns.unsigned_abs());
            let advance = skipped_ticks.saturating_mul(period_ns.unsigned_abs());
            next_tick = next_tick.saturating_add(i64::try_from(advance).unwrap_or(i64::MAX));
            gaps.push(Gap {
                start_ns: last_ns,
                end_ns: t,
                skipped_ticks,
            });
        }
        // Every message of this instant, then one tick for it.
        let mut command = false;
        while let Some(&(tm, m)) = msgs.get(i) {
            if tm != t {
                break;
            }
            i += 1;
            if m.topic == topics[1] {
                match decode_cdr::<Odometry>(&m.data) {
                    Some(o) => {
                        let tw = &o.twist.twist;
                        measured.push((
                            t,
                            rollguard_core::Twist {
                                v_mps: tw.linear.x,
                                w_radps: tw.angular.z,
                            },
                        ));
                        let _ = sup.on_odometry(t, stamp(o.header.stamp), tw);
                    }
                    None => sup.count_malformed(Input::Odometry),
                }
            } else if m.topic == topics[2] {
                match decode_cdr::<Imu>(&m.data) {
                    Some(imu) => {
                        let _ = sup.on_imu_message(t, stamp(imu.header.stamp), &imu);
                    }
                    None => sup.count_malformed(Input::Imu),
                }
            } else {
                let decoded = match cmd_kind {
                    CmdKind::Stamped => decode_cdr::<TwistStamped>(&m.data)
                        .map(|c| (stamp(c.header.stamp), c.twist)),
                    CmdKind::Plain => decode_cdr::<Twist>(&m.data).map(|c| (None, c)),
                };
                match decoded {
                    Some((s, twist)) => {
                        let _ = sup.on_command(t, s, &twist);
                        command = true;
                    }
                    None => sup.count_malformed(Input::Command),
                }
            }
        }
        // The node decides at once on a new command, and on its timer.
        if command || next_tick == t {
            ticks.push((t, sup.tick(Now::same(t))));
        }
        if next_tick == t {
            next_tick = next_tick.saturating_add(period_ns);
        }
        last_ns = t;
    }
    Ok(Replay {
        ticks,
        counters: sup.counters(),
        start_ns,
        topics,
        gaps,
        measured,
        stale_horizon_ns,
        unplayable_log_times,
    })
}

/// How long the timer ticks on after the last message, ns: every input's
/// timeout (and the monitor's state-age limit) plus one period, so that the
/// last tick before a gap sees every input stale.
fn stale_horizon_ns(settings: &Settings, node: &NodeSettings, period_ns: i64) -> i64 {
    let t = &node.timeouts;
    let longest_s = [t.cmd_s, t.odom_s, t.imu_s]
        .into_iter()
        .flatten()
        .chain([settings.max_state_age_s])
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    ((longest_s * 1e9).ceil() as i64).saturating_add(period_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_cdr_matches_the_bag_crates_hand_written_cdr() {
        // Two independent encoders of the same message must agree byte for
        // byte, or the node and the bags would disagree on the wire format.
        let hand = rollguard_bag::msgs::encode_twist_stamped(12.5, "base_link", 0.5, -0.25);
        let (sec, nanosec) = rollguard_bag::msgs::stamp(12.5);
        let ours = TwistStamped {
            header: crate::msgs::Header {
                stamp: crate::msgs::Time { sec, nanosec },
                frame_id: "base_link".into(),
            },
            twist: Twist::planar(0.5, -0.25),
        };
        assert_eq!(encode_cdr(&ours).unwrap(), hand);
        let back: TwistStamped = decode_cdr(&hand).unwrap();
        assert_eq!(back, ours);
    }

    #[test]
    fn odometry_and_imu_round_trip_through_cdr() {
        let mut o = Odometry::default();
        o.twist.twist = Twist::planar(0.7, 0.1);
        o.pose.covariance.0[35] = 3.0;
        let back: Odometry = decode_cdr(&encode_cdr(&o).unwrap()).unwrap();
        assert_eq!(back, o);
        let hand = rollguard_bag::msgs::encode_odometry(
            1.0,
            "odom",
            "base_link",
            [1.0, 2.0, 3.0],
            [0.0, 0.0, 0.0, 1.0],
            0.7,
            0.1,
        );
        let h: Odometry = decode_cdr(&hand).unwrap();
        assert_eq!(h.child_frame_id, "base_link");
        assert_eq!(h.pose.pose.position.z, 3.0);
        assert_eq!(h.twist.twist.linear.x, 0.7);
        assert_eq!(h.twist.twist.angular.z, 0.1);
        let hand = rollguard_bag::msgs::encode_imu(
            1.0,
            "imu",
            [0.1, 0.0, 0.0, 0.995],
            [0.0; 3],
            [0.0, 0.0, 9.8],
        );
        let i: Imu = decode_cdr(&hand).unwrap();
        assert_eq!(i.orientation.x, 0.1);
        assert_eq!(i.linear_acceleration.z, 9.8);
    }

    /// A bag of `(t_ns, topic)` messages: commands (0.5 m/s, 0.2 rad/s),
    /// odometry at that twist, a level IMU; every stamp its log time.
    fn bag(times: &[(u64, &str)]) -> Vec<BagMessage> {
        times
            .iter()
            .map(|&(t, topic)| {
                let header = crate::msgs::Header {
                    stamp: crate::msgs::Time::from_ns(t.min(i64::MAX as u64) as i64),
                    frame_id: "base_link".into(),
                };
                let (type_name, data) = match topic {
                    "/odom" => {
                        let mut o = Odometry {
                            header,
                            ..Default::default()
                        };
                        o.twist.twist = Twist::planar(0.5, 0.2);
                        ("nav_msgs/msg/Odometry", encode_cdr(&o))
                    }
                    "/imu" => {
                        let mut i = Imu {
                            header,
                            ..Default::default()
                        };
                        i.linear_acceleration.z = 9.81;
                        ("sensor_msgs/msg/Imu", encode_cdr(&i))
                    }
                    _ => (
                        "geometry_msgs/msg/TwistStamped",
                        encode_cdr(&TwistStamped {
                            header,
                            twist: Twist::planar(0.5, 0.2),
                        }),
                    ),
                };
                BagMessage {
                    topic: topic.into(),
                    type_name: type_name.into(),
                    log_time_ns: t,
                    data: data.unwrap(),
                }
            })
            .collect()
    }

    /// Every input at 50 Hz over `[from_s, to_s)`, from log time `base_ns`.
    fn drive(base_ns: u64, from_s: f64, to_s: f64) -> Vec<(u64, &'static str)> {
        let mut out = Vec::new();
        let mut k = (from_s * 50.0).round() as u64;
        while (k as f64) / 50.0 < to_s {
            let t = base_ns + k * 20_000_000;
            out.extend([(t, "/odom"), (t, "/imu"), (t + 1000, "/cmd_vel_in")]);
            k += 1;
        }
        out
    }

    fn run(messages: &[BagMessage]) -> Replay {
        replay(
            messages,
            rollguard_core::presets::husky(),
            Settings::default(),
            &NodeSettings::default(),
        )
        .unwrap()
    }

    #[test]
    fn a_gap_in_the_log_is_replayed_as_a_gap_bounded_by_the_messages_not_log_time() {
        let base = 1_700_000_000_000_000_000u64;
        let hour = 3_600_000_000_000u64;
        // 2 s, a one-hour gap, 2 s, then one IMU message 10^15 ns later and
        // one past what i64 ns can hold.
        let mut times = drive(base, 0.0, 2.0);
        times.extend(drive(base + hour, 2.0, 4.0));
        let far = base + hour + 4_000_000_000 + 1_000_000_000_000_000;
        times.push((far, "/imu"));
        times.push((u64::MAX, "/odom"));
        let messages = bag(&times);
        let r = run(&messages);
        // Ticks: 100 commands and about 100 timer ticks per 2 s, plus at
        // most the stale horizon's 26 timer ticks per gap — not 180,000.
        assert!(r.ticks.len() < 500, "{} ticks", r.ticks.len());
        assert_eq!(r.unplayable_log_times, 1);
        assert_eq!(
            r.stale_horizon_ns, 520_000_000,
            "0.5 s command timeout + 20 ms"
        );
        assert_eq!(r.gaps.len(), 2, "{:?}", r.gaps);
        let g = r.gaps[0];
        assert_eq!(g.start_ns as u64, base + 1_980_001_000);
        assert_eq!(g.end_ns as u64, base + hour + 2_000_000_000);
        assert!(
            (g.length_s() - 3600.019999).abs() < 1e-5,
            "{}",
            g.length_s()
        );
        assert!(g.skipped_ticks > 179_000);
        assert_eq!(r.gaps[1].end_ns as u64, far);
        // Before each gap the timer ticked on until every input was stale:
        // the fail-safe shows, on the last tick before the gap.
        for g in &r.gaps {
            let before: Vec<_> = r
                .ticks
                .iter()
                .filter(|(t, _)| *t > g.start_ns && *t < g.end_ns)
                .collect();
            let (t_last, last) = before.last().unwrap();
            assert!(*t_last - g.start_ns <= r.stale_horizon_ns);
            assert!(*t_last - g.start_ns > r.stale_horizon_ns - 20_000_000);
            assert!(last.fault.is_some(), "{last:?}");
            assert_eq!(last.decision.action, Action::Brake);
            assert!(last.publish.is_some_and(|p| p.w_radps == 0.0));
        }
        // Ticks resume at the next message, on the timer's grid.
        let after: Vec<i64> = r
            .ticks
            .iter()
            .map(|(t, _)| *t)
            .filter(|t| *t >= r.gaps[0].end_ns && *t < r.gaps[0].end_ns + 100_000_000)
            .collect();
        assert_eq!(after[0], r.gaps[0].end_ns);
        assert!(after.len() >= 5, "{after:?}");
    }

    #[test]
    fn replay_makes_one_output_per_tick_time() {
        let base = 1_000_000_000u64;
        // Commands exactly on the timer's grid, and two at the same instant.
        let mut times = Vec::new();
        for k in 0..50u64 {
            let t = base + k * 20_000_000;
            times.extend([(t, "/odom"), (t, "/imu"), (t, "/cmd_vel_in")]);
            if k % 10 == 0 {
                times.push((t, "/cmd_vel_in"));
            }
        }
        let r = run(&bag(&times));
        assert!(r.ticks.len() >= 49);
        for w in r.ticks.windows(2) {
            assert!(w[0].0 < w[1].0, "two ticks at {} ns", w[0].0);
        }
        // The second command at an instant repeats the first's stamp: it is
        // ignored (a stuck stamp must not keep a stream fresh), not a tick.
        assert_eq!(r.counters.command.accepted, 50);
        assert_eq!(r.counters.command.ignored, 5);
    }

    #[test]
    fn garbage_payloads_decode_to_none_not_a_panic() {
        assert!(decode_cdr::<Odometry>(&[]).is_none());
        assert!(decode_cdr::<Odometry>(&[0, 1, 0, 0, 1, 2, 3]).is_none());
        assert!(decode_cdr::<Imu>(&[9, 9, 9, 9]).is_none());
    }
}
