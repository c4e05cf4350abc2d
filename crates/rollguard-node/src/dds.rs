//! The ROS 2 node: DDS through `ros2-client`/`rustdds`, one thread, a
//! `mio` poll over the three subscriptions with the tick timer as its
//! timeout. A new command is decided and published at once (so the added
//! latency is the monitor's, not the timer's); the timer ticks at the
//! configured rate whether or not commands arrive, so stale inputs are
//! caught and the platform keeps getting stops.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mio::{Events, Poll, PollOpt, Ready, Token};
use ros2_client::ros2::{policy, QosPolicies, QosPolicyBuilder};
use ros2_client::{
    AService, Context, ContextOptions, Message, MessageTypeName, Name, Node, NodeName, NodeOptions,
    ParameterValue, Publisher, Server, ServiceMapping, ServiceTypeName, Subscription,
};
use serde::{de::DeserializeOwned, Serialize};

use rollguard_config::{CommandType, NodeSettings};
use rollguard_core::{Platform, Settings};

use crate::msgs::{
    Clock, DiagnosticArray, DiagnosticStatus, Header, Imu, KeyValue, MonitorState, Odometry, Time,
    Twist, TwistStamped,
};
use crate::supervisor::{Input, Now, Supervisor, Tick};

/// Why the node could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The monitor could not be built from the platform and settings.
    #[error("monitor setup: {0:?}")]
    Setup(rollguard_core::SetupError),
    /// The interface guard refused.
    #[error(transparent)]
    Interfaces(#[from] crate::interfaces::InterfaceError),
    /// A name is not a valid ROS name.
    #[error("ROS name `{name}`: {message}")]
    Name {
        /// The name.
        name: String,
        /// ros2-client's message.
        message: String,
    },
    /// DDS could not create an entity.
    #[error("DDS: {0}")]
    Dds(String),
    /// Polling failed.
    #[error("poll: {0}")]
    Poll(#[from] std::io::Error),
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e:?}"))
}

/// ROS 2's default QoS (rmw_qos_profile_default): reliable, volatile,
/// keep-last 10.
pub fn default_qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: ros2_client::ros2::Duration::from_millis(100),
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast { depth: 10 })
        .build()
}

/// ROS 2's sensor-data QoS (rmw_qos_profile_sensor_data): best effort,
/// volatile, keep-last 5.
pub fn sensor_qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::BestEffort)
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast { depth: 5 })
        .build()
}

/// System time, ns since the epoch: the clock ROS stamps use.
pub fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(i64::MAX as u128) as i64)
}

/// The DDS domain: the setting, else `ROS_DOMAIN_ID` (ros2-client does not
/// read it), else 0. A `ROS_DOMAIN_ID` that is not a number in [0, 232] is
/// an error, not silently 0.
pub fn domain_id(setting: Option<u16>, env: Option<&str>) -> Result<u16, String> {
    if let Some(d) = setting {
        return Ok(d);
    }
    match env.map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => match s.parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(format!(
                "ROS_DOMAIN_ID must be a number in [0, 232], found `{s}`"
            )),
        },
    }
}

/// `std_srvs/srv/SetBool` and `nav2_msgs/srv/Toggle` requests (one bool;
/// the same layout on the wire).
#[derive(Clone, Debug, serde::Deserialize, Serialize)]
struct BoolRequest {
    data: bool,
}
impl Message for BoolRequest {}

/// Their responses.
#[derive(Clone, Debug, serde::Deserialize, Serialize)]
struct BoolResponse {
    success: bool,
    message: String,
}
impl Message for BoolResponse {}

type BoolService = AService<BoolRequest, BoolResponse>;

fn param_value(v: &ParameterValue) -> crate::params::Value {
    use crate::params::Value;
    match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Double(d) => Value::Double(*d),
        // `ros2 param set /rollguard rho_max 1` sends an integer.
        ParameterValue::Integer(i) => Value::Double(*i as f64),
        ParameterValue::String(t) => Value::Text(t.clone()),
        ParameterValue::NotSet => Value::Other("nothing"),
        _ => Value::Other("an array"),
    }
}

/// What the node's parameters ask for now (a parameter that cannot be read
/// keeps the value the node started with).
fn requested(node: &Node, start: Settings) -> crate::params::Requested {
    use crate::params::{self, Value};
    let get = |name| node.get_parameter(name).map(|v| param_value(&v));
    let mut settings = start;
    if let Some(Value::Text(t)) = get(params::MODE) {
        settings.mode = params::parse_mode(&t).unwrap_or(start.mode);
    }
    if let Some(Value::Double(r)) = get(params::RHO_MAX) {
        settings.rho_max = r;
    }
    crate::params::Requested {
        enabled: !matches!(get(params::ENABLED), Some(Value::Bool(false))),
        settings,
    }
}

/// Answers every waiting request of an enable service by setting the
/// `enabled` parameter (the loop applies it), as Nav2's Toggle does.
fn serve_enable(server: &Server<BoolService>, node: &Node) {
    while let Ok(Some((id, req))) = server.receive_request() {
        let result = node.set_parameter(crate::params::ENABLED, ParameterValue::Boolean(req.data));
        let response = BoolResponse {
            success: result.is_ok(),
            message: match (result, req.data) {
                (Err(e), _) => e,
                (Ok(()), true) => "rollguard enabled: commands are monitored".into(),
                (Ok(()), false) => "rollguard disabled: commands pass unchanged".into(),
            },
        };
        let _ = server.send_response(id, response);
    }
}

use crate::lifecycle::{self, State};
use crate::msgs::{
    ChangeStateRequest, ChangeStateResponse, EmptyRequest, GetAvailableStatesResponse,
    GetAvailableTransitionsResponse, GetStateResponse, LifecycleId, TransitionDescription,
    TransitionEvent,
};

impl Message for ChangeStateRequest {}
impl Message for ChangeStateResponse {}
impl Message for EmptyRequest {}
impl Message for GetStateResponse {}
impl Message for GetAvailableStatesResponse {}
impl Message for GetAvailableTransitionsResponse {}

fn state_id(s: State) -> LifecycleId {
    LifecycleId {
        id: s as u8,
        label: s.label().into(),
    }
}

fn transition_description(t: lifecycle::Transition) -> TransitionDescription {
    TransitionDescription {
        transition: LifecycleId {
            id: t.id,
            label: t.label.into(),
        },
        start_state: state_id(t.from),
        goal_state: state_id(t.to),
    }
}

/// The lifecycle's four services and its event topic.
struct Lifecycle {
    state: State,
    change: Server<AService<ChangeStateRequest, ChangeStateResponse>>,
    get: Server<AService<EmptyRequest, GetStateResponse>>,
    states: Server<AService<EmptyRequest, GetAvailableStatesResponse>>,
    transitions: Server<AService<EmptyRequest, GetAvailableTransitionsResponse>>,
    events: Publisher<TransitionEvent>,
}

impl Lifecycle {
    /// Answers every waiting request; a transition changes `state` and is
    /// published on `~/transition_event`. Returns whether the state changed.
    fn serve(&mut self, ros_ns: i64) -> bool {
        let before = self.state;
        while let Ok(Some((id, req))) = self.change.receive_request() {
            let t = lifecycle::requested(self.state, req.transition.id, &req.transition.label);
            if let Some(t) = t {
                eprintln!(
                    "rollguard node: lifecycle {} -> {} ({})",
                    t.from.label(),
                    t.to.label(),
                    t.label
                );
                self.state = t.to;
                let d = transition_description(t);
                let _ = self.events.publish(TransitionEvent {
                    timestamp: ros_ns.max(0) as u64,
                    transition: d.transition,
                    start_state: d.start_state,
                    goal_state: d.goal_state,
                });
            }
            let _ = self.change.send_response(
                id,
                ChangeStateResponse {
                    success: t.is_some(),
                },
            );
        }
        while let Ok(Some((id, _))) = self.get.receive_request() {
            let current_state = state_id(self.state);
            let _ = self
                .get
                .send_response(id, GetStateResponse { current_state });
        }
        while let Ok(Some((id, _))) = self.states.receive_request() {
            let available_states = State::ALL.into_iter().map(state_id).collect();
            let _ = self
                .states
                .send_response(id, GetAvailableStatesResponse { available_states });
        }
        while let Ok(Some((id, _))) = self.transitions.receive_request() {
            let available_transitions = lifecycle::available(self.state)
                .map(transition_description)
                .collect();
            let _ = self.transitions.send_response(
                id,
                GetAvailableTransitionsResponse {
                    available_transitions,
                },
            );
        }
        self.state != before
    }
}

enum CmdSub {
    Stamped(Subscription<TwistStamped>),
    Plain(Subscription<Twist>),
}

enum CmdPub {
    Stamped(Publisher<TwistStamped>),
    Plain(Publisher<Twist>),
}

/// The shortest time between two decisions on new commands: 2 ms, at most
/// 500 command decisions per second, faster than any autonomy publishes
/// (nav2's controller server defaults to 20 Hz, teleoperation 10-50 Hz). A
/// faster stream is decided every 2 ms, its latest command winning, so its
/// work (one monitor step and two publications per decision) stays bounded:
/// under a 10 kHz flood the node used to decide about 1,100 times a second,
/// and rustdds's writer back-pressure then stalled the loop past whole
/// timer periods (5-8 missed ticks in 10 s, the timer at 48.6 Hz).
pub const COMMAND_DECISION_INTERVAL: Duration = Duration::from_millis(2);

/// When to decide: on the timer, and on new commands at once but at most
/// once per [`COMMAND_DECISION_INTERVAL`] (a timer tick decides on the
/// latest command too).
#[derive(Clone, Copy, Debug, Default)]
struct CommandGate {
    /// A command arrived that no decision has seen yet.
    pending: bool,
    /// The last decision.
    last: Option<Instant>,
}

impl CommandGate {
    /// Whether to decide now; records the decision if so.
    fn decide(&mut self, now: Instant, new_commands: bool, timer_due: bool) -> bool {
        self.pending |= new_commands;
        let command_due = self.pending
            && self
                .last
                .is_none_or(|at| now >= at + COMMAND_DECISION_INTERVAL);
        if !(timer_due || command_due) {
            return false;
        }
        self.pending = false;
        self.last = Some(now);
        true
    }

    /// When the loop must wake at the latest: the next timer tick, or
    /// sooner for a command waiting out the interval.
    fn deadline(&self, next_tick: Instant) -> Instant {
        match (self.pending, self.last) {
            (true, Some(at)) => next_tick.min(at + COMMAND_DECISION_INTERVAL),
            _ => next_tick,
        }
    }
}

/// The pause before the spinner creates its six parameter-service writers
/// (see the note in [`run`]): long enough for a loaded machine to schedule
/// rustdds's event loop once; paid once at start-up.
const WRITER_BURST_PAUSE: Duration = Duration::from_millis(100);

/// Counts of what the node published.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Published {
    /// Messages on `cmd_vel_out`.
    pub commands: u64,
    /// Ticks (decisions), of the timer and on new commands.
    pub ticks: u64,
    /// Ticks of the timer: at `rate_hz` whatever arrives, so
    /// `timer_ticks` per second of wall time is the node's tick rate.
    pub timer_ticks: u64,
    /// Timer periods skipped because the loop fell a whole period behind
    /// (it re-aligns the timer rather than bursting).
    pub missed_ticks: u64,
    /// Publish calls that failed.
    pub failed: u64,
    /// Time spent inside publish calls, microseconds. rustdds blocks a
    /// publish (up to the QoS's 100 ms `max_blocking_time`) while its own
    /// event-loop thread is behind, so where `missed_ticks` grows, this says
    /// whether publishing or something else (the machine) held the loop.
    pub publish_us: u64,
    /// The longest single pass of the loop since the previous /diagnostics
    /// message, from a wake to the next wait, microseconds (draining,
    /// deciding, publishing).
    pub longest_pass_us: u64,
}

/// The absolute ROS name of `topic` in `namespace`. ros2-client 0.8.2
/// resolves a relative name in the root namespace `/` to `rt//name`, which
/// no other DDS participant uses, so the node resolves names itself and hands
/// ros2-client absolute ones.
pub fn resolve_topic(namespace: &str, topic: &str) -> String {
    rollguard_config::resolve_topic(namespace, topic)
}

fn topic(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
    qos: &QosPolicies,
) -> Result<ros2_client::rustdds::Topic, NodeError> {
    let name = &resolve_topic(node.namespace(), name);
    let n = Name::parse(name).map_err(|e| NodeError::Name {
        name: name.to_string(),
        message: format!("{e:?}"),
    })?;
    node.create_topic(&n, MessageTypeName::new(pkg, ty), qos)
        .map_err(dds("create topic"))
}

fn subscribe<M: 'static + DeserializeOwned>(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
    qos: &QosPolicies,
) -> Result<Subscription<M>, NodeError> {
    let t = topic(node, name, pkg, ty, qos)?;
    node.create_subscription::<M>(&t, Some(qos.clone()))
        .map_err(dds("create subscription"))
}

fn advertise<M: Serialize>(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
    qos: &QosPolicies,
) -> Result<Publisher<M>, NodeError> {
    let t = topic(node, name, pkg, ty, qos)?;
    node.create_publisher::<M>(&t, Some(qos.clone()))
        .map_err(dds("create publisher"))
}

/// Drains a subscription (at most `cap` samples, so a flood cannot starve
/// the timer), handing each to `f`; a sample that does not decode is
/// counted as malformed and skipped.
fn drain<M: 'static + DeserializeOwned>(
    sub: &Subscription<M>,
    sup: &mut Supervisor,
    input: Input,
    cap: usize,
    mut f: impl FnMut(&mut Supervisor, M),
) -> usize {
    let mut n = 0;
    for _ in 0..cap {
        match sub.take() {
            Ok(Some((m, _info))) => {
                f(sup, m);
                n += 1;
            }
            Ok(None) => break,
            Err(_) => sup.count_malformed(input),
        }
    }
    n
}

fn stamp_of(t: Time) -> Option<i64> {
    (!t.is_zero()).then(|| t.to_ns())
}

pub(crate) fn state_msg(tick: &Tick, stamp: Time) -> MonitorState {
    let d = &tick.decision;
    MonitorState {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        safety_class: d.class.as_str().into(),
        action: d.action.as_str().into(),
        limit_scale: d.limit_scale,
        peak_index: d.peak_index,
        peak_side: d.peak_side.as_str().into(),
        output_peak_index: d.output_peak_index,
        index_now: d.index_now,
        margin: d.margin,
        time_to_limit_s: d.time_to_limit_s.unwrap_or(f64::NAN),
        reason_code: tick.reason_code().into(),
        reason: tick.reason_text(),
        command_in: Twist::planar(tick.proposed.v_mps, tick.proposed.w_radps),
        command_out: Twist::planar(d.output.v_mps, d.output.w_radps),
    }
}

fn diagnostics_msg(
    tick: &Tick,
    sup: &Supervisor,
    out: &Published,
    node_name: &str,
    stamp: Time,
) -> DiagnosticArray {
    let d = &tick.decision;
    let c = sup.counters();
    let kv = |k: &str, v: String| KeyValue {
        key: k.into(),
        value: v,
    };
    let mut values = vec![
        kv("class", d.class.as_str().into()),
        kv("action", d.action.as_str().into()),
        kv("peak_index", format!("{:.4}", d.peak_index)),
        kv("index_now", format!("{:.4}", d.index_now)),
        kv("margin", format!("{:.4}", d.margin)),
        kv(
            "time_to_limit_s",
            d.time_to_limit_s
                .map_or("none".into(), |t| format!("{t:.3}")),
        ),
        kv("limit_scale", format!("{:.3}", d.limit_scale)),
        kv("reason_code", tick.reason_code().into()),
        kv("reason", tick.reason_text()),
        kv(
            "cmd_out",
            match (tick.publish, tick.fault) {
                (Some(_), _) => "publishing".into(),
                (
                    None,
                    Some(
                        crate::supervisor::InputFault::Missing(Input::Command)
                        | crate::supervisor::InputFault::Stale {
                            input: Input::Command,
                            ..
                        },
                    ),
                ) => "silent: the command source is idle and the stop is done".into(),
                (None, _) => "silent: on_failure = \"stop-publishing\"".into(),
            },
        ),
    ];
    for (name, counts) in [
        ("command", c.command),
        ("odometry", c.odometry),
        ("imu", c.imu),
    ] {
        values.push(kv(&format!("{name}_accepted"), counts.accepted.to_string()));
        values.push(kv(&format!("{name}_rejected"), counts.rejected.to_string()));
        values.push(kv(
            &format!("{name}_malformed"),
            counts.malformed.to_string(),
        ));
        values.push(kv(&format!("{name}_ignored"), counts.ignored.to_string()));
    }
    values.push(kv("ticks", out.ticks.to_string()));
    values.push(kv("timer_ticks", out.timer_ticks.to_string()));
    values.push(kv("missed_ticks", out.missed_ticks.to_string()));
    values.push(kv("publish_us", out.publish_us.to_string()));
    values.push(kv("longest_pass_us", out.longest_pass_us.to_string()));
    if let Some(r) = sup.last_rejection() {
        values.push(kv("last_rejection", r.to_string()));
    }
    values.push(kv("enabled", sup.enabled().to_string()));
    values.push(kv("mode", sup.settings().mode.as_str().into()));
    values.push(kv("rho_max", format!("{}", sup.settings().rho_max)));
    if let Some(p) = sup.pending_settings() {
        values.push(kv(
            "pending_settings",
            format!(
                "mode {}, rho_max {}: in force once the command source is idle and the output zero",
                p.mode.as_str(),
                p.rho_max
            ),
        ));
    }
    if let Some((seen, expected)) = sup.unexpected_imu_frame() {
        values.push(kv(
            "imu_frame",
            format!(
                "imu messages are in frame `{seen}`, [node.imu] frame_id is `{expected}`: \
                 the attitude is only right if [node.imu] mount_rpy_deg is the \
                 base_link -> {seen} rotation"
            ),
        ));
    }
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level: tick.level as u8,
            name: format!("{node_name}: rollover monitor"),
            message: tick.reason_text(),
            hardware_id: String::new(),
            values,
        }],
    }
}

/// Runs the node until `stop` is set. `ready` is called once every DDS
/// entity exists (the binary prints the topic table then).
pub fn run(
    platform: Platform,
    settings: Settings,
    node_settings: &NodeSettings,
    domain: u16,
    stop: &AtomicBool,
    ready: impl FnOnce(&[String]),
) -> Result<Published, NodeError> {
    let interfaces = crate::interfaces::check(&node_settings.interfaces)?;
    // Arrivals, ticks and the monitor run on the monotonic clock; system
    // time only meets header stamps (see `supervisor`).
    let t0 = Instant::now();
    let wall_mono_ns = move || t0.elapsed().as_nanos().min(i64::MAX as u128) as i64;
    // Under use_sim_time both clocks are the simulator's (/clock), as
    // rclcpp's are: inputs age in simulated time, whatever the simulator's
    // real-time factor. The monitor's epoch is then simulated time 0.
    let sim_time = node_settings.use_sim_time;
    let epoch_ns = if sim_time { 0 } else { wall_mono_ns() };
    let make_supervisor =
        || Supervisor::new(platform, settings, node_settings, epoch_ns).map_err(NodeError::Setup);
    let mut sup = make_supervisor()?;
    let ctx =
        Context::with_options(ContextOptions::new().domain_id(domain)).map_err(dds("context"))?;
    let node_name = NodeName::new(&node_settings.namespace, &node_settings.name).map_err(|e| {
        NodeError::Name {
            name: format!("{}/{}", node_settings.namespace, node_settings.name),
            message: format!("{e:?}"),
        }
    })?;
    // Parameters: declared with the settings the node starts with, each
    // checked before ros2-client accepts it (crate::params).
    let start = settings;
    let options = NodeOptions::new()
        .enable_rosout(false)
        .declare_parameter(crate::params::ENABLED, ParameterValue::Boolean(true))
        .declare_parameter(
            crate::params::MODE,
            ParameterValue::String(settings.mode.as_str().into()),
        )
        .declare_parameter(
            crate::params::RHO_MAX,
            ParameterValue::Double(settings.rho_max),
        )
        .parameter_validator(Box::new(move |name, value| {
            crate::params::check(name, &param_value(value), &start)
        }));
    let mut node = ctx.new_node(node_name, options).map_err(dds("node"))?;
    let t = &node_settings.topics;
    let (qos, sensor) = (default_qos(), sensor_qos());
    let cmd_sub = match node_settings.cmd_in_type {
        CommandType::TwistStamped => CmdSub::Stamped(subscribe(
            &mut node,
            &t.cmd_in,
            "geometry_msgs",
            "TwistStamped",
            &qos,
        )?),
        CommandType::Twist => CmdSub::Plain(subscribe(
            &mut node,
            &t.cmd_in,
            "geometry_msgs",
            "Twist",
            &qos,
        )?),
    };
    let cmd_pub = match node_settings.cmd_out_type {
        CommandType::TwistStamped => CmdPub::Stamped(advertise(
            &mut node,
            &t.cmd_out,
            "geometry_msgs",
            "TwistStamped",
            &qos,
        )?),
        CommandType::Twist => CmdPub::Plain(advertise(
            &mut node,
            &t.cmd_out,
            "geometry_msgs",
            "Twist",
            &qos,
        )?),
    };
    let odom_sub: Subscription<Odometry> =
        subscribe(&mut node, &t.odom, "nav_msgs", "Odometry", &qos)?;
    let imu_sub: Subscription<Imu> = subscribe(&mut node, &t.imu, "sensor_msgs", "Imu", &sensor)?;
    // The IMU's mounting, when the config leaves it to /tf_static:
    // transient local, so the latched transforms of robot_state_publisher
    // arrive however late this node starts.
    let tf_sub: Option<Subscription<crate::msgs::TfMessage>> = if sup.needs_imu_mount() {
        let latched = QosPolicyBuilder::new()
            .reliability(policy::Reliability::Reliable {
                max_blocking_time: ros2_client::ros2::Duration::from_millis(100),
            })
            .durability(policy::Durability::TransientLocal)
            .history(policy::History::KeepLast { depth: 100 })
            .build();
        Some(subscribe(
            &mut node,
            &t.tf_static,
            "tf2_msgs",
            "TFMessage",
            &latched,
        )?)
    } else {
        None
    };
    let mut tree = crate::mount::StaticTree::default();
    // Best effort matches a reliable /clock publisher too (Gazebo's).
    let clock_sub: Option<Subscription<Clock>> = if sim_time {
        Some(subscribe(
            &mut node,
            "/clock",
            "rosgraph_msgs",
            "Clock",
            &sensor,
        )?)
    } else {
        None
    };
    let diag_pub: Publisher<DiagnosticArray> = advertise(
        &mut node,
        &t.diagnostics,
        "diagnostic_msgs",
        "DiagnosticArray",
        &qos,
    )?;
    let state_pub: Publisher<MonitorState> =
        advertise(&mut node, &t.state, "rollguard_msgs", "MonitorState", &qos)?;

    // rustdds 0.11.8 (the newest 0.11, which ros2-client 0.8 requires)
    // holds its discovery database's write lock while it hands a new writer
    // to its event loop over a 10-slot channel, and blocks when the channel
    // is full; the event loop may be waiting for that lock (it reads the
    // database for every remote participant it discovers). Eleven writers
    // in a row (ros_discovery_info, parameter_events, this node's three,
    // the spinner's six parameter services) deadlocked the node at start-up
    // whenever other participants were being discovered: the interop
    // test's "Twist node: 0 outputs in 30 s", and 3 of about 12 start-ups
    // on this loaded 2-core machine (seen in gdb: the main thread in the
    // sixth parameter service's create_datawriter, the event loop and the
    // discovery thread waiting for the database lock). Fixed upstream after
    // 0.11.8 (RustDDS pull request 440). Until then: two bursts, of five
    // writers and of six, each too short to fill the channel, and between
    // them a pause, holding no DDS lock, in which the event loop drains it.
    std::thread::sleep(WRITER_BURST_PAUSE);
    // The spinner keeps the node visible in the ROS graph (ros_discovery_info).
    let spinner = node.spinner().map_err(dds("spinner"))?;
    std::thread::Builder::new()
        .name("ros2-spinner".into())
        .spawn(move || {
            let _ = futures::executor::block_on(spinner.spin());
        })?;

    // The enable services: two more writers, after another pause (see above).
    std::thread::sleep(WRITER_BURST_PAUSE);
    let service_qos = default_qos();
    // A node-private name `~/base`, absolute (ros2-client expands no `~`):
    // /<namespace>/<node>/base, one slash in the root namespace.
    let private = |base: &str| {
        let full = resolve_topic(
            &node_settings.namespace,
            &format!("{}/{base}", node_settings.name),
        );
        Name::parse(&full).map_err(|e| NodeError::Name {
            name: full.clone(),
            message: format!("{e:?}"),
        })
    };
    let enable_server = |node: &mut Node, base: &str, pkg: &str, ty: &str| {
        let name = private(base)?;
        node.create_server::<BoolService>(
            ServiceMapping::Enhanced,
            &name,
            &ServiceTypeName::new(pkg, ty),
            service_qos.clone(),
            service_qos.clone(),
        )
        .map_err(dds("create server"))
    };
    // `~/enable` (std_srvs/SetBool) and `~/toggle` (nav2_msgs/Toggle, as
    // Nav2's collision_monitor serves it on Jazzy): both set `enabled`.
    let enable_srv = enable_server(&mut node, "enable", "std_srvs", "SetBool")?;
    let toggle_srv = enable_server(&mut node, "toggle", "nav2_msgs", "Toggle")?;

    // The lifecycle: four services and the event topic, five more writers.
    std::thread::sleep(WRITER_BURST_PAUSE);
    let srv_type = |ty: &str| ServiceTypeName::new("lifecycle_msgs", ty);
    let mut life = Lifecycle {
        state: if node_settings.managed {
            State::Unconfigured
        } else {
            State::Active
        },
        change: node
            .create_server(
                ServiceMapping::Enhanced,
                &private("change_state")?,
                &srv_type("ChangeState"),
                service_qos.clone(),
                service_qos.clone(),
            )
            .map_err(dds("create server"))?,
        get: node
            .create_server(
                ServiceMapping::Enhanced,
                &private("get_state")?,
                &srv_type("GetState"),
                service_qos.clone(),
                service_qos.clone(),
            )
            .map_err(dds("create server"))?,
        states: node
            .create_server(
                ServiceMapping::Enhanced,
                &private("get_available_states")?,
                &srv_type("GetAvailableStates"),
                service_qos.clone(),
                service_qos.clone(),
            )
            .map_err(dds("create server"))?,
        transitions: node
            .create_server(
                ServiceMapping::Enhanced,
                &private("get_available_transitions")?,
                &srv_type("GetAvailableTransitions"),
                service_qos.clone(),
                service_qos.clone(),
            )
            .map_err(dds("create server"))?,
        events: advertise(
            &mut node,
            &format!("{}/transition_event", node_settings.name),
            "lifecycle_msgs",
            "TransitionEvent",
            &qos,
        )?,
    };
    sup.set_active(life.state == State::Active);

    let poll = Poll::new()?;
    const CMD: Token = Token(0);
    const ODOM: Token = Token(1);
    const IMU: Token = Token(2);
    match &cmd_sub {
        CmdSub::Stamped(s) => poll.register(s, CMD, Ready::readable(), PollOpt::edge())?,
        CmdSub::Plain(s) => poll.register(s, CMD, Ready::readable(), PollOpt::edge())?,
    }
    poll.register(&odom_sub, ODOM, Ready::readable(), PollOpt::edge())?;
    poll.register(&imu_sub, IMU, Ready::readable(), PollOpt::edge())?;
    poll.register(&enable_srv, Token(4), Ready::readable(), PollOpt::edge())?;
    poll.register(&toggle_srv, Token(5), Ready::readable(), PollOpt::edge())?;
    poll.register(&life.change, Token(6), Ready::readable(), PollOpt::edge())?;
    poll.register(&life.get, Token(7), Ready::readable(), PollOpt::edge())?;
    poll.register(&life.states, Token(8), Ready::readable(), PollOpt::edge())?;
    poll.register(
        &life.transitions,
        Token(9),
        Ready::readable(),
        PollOpt::edge(),
    )?;
    let mut last_requested = requested(&node, start);
    if let Some(c) = &clock_sub {
        poll.register(c, Token(3), Ready::readable(), PollOpt::edge())?;
    }
    if let Some(tf) = &tf_sub {
        poll.register(tf, Token(10), Ready::readable(), PollOpt::edge())?;
    }
    let mut sim_ns: Option<i64> = None;
    ready(&interfaces);

    let period = Duration::from_secs_f64(1.0 / node_settings.rate_hz);
    let mut next_tick = Instant::now() + period;
    let mut events = Events::with_capacity(16);
    let mut out = Published::default();
    let mut last_frame = String::new();
    // /diagnostics at 1 Hz (diagnostic_updater's default period), and at
    // once whenever the level changes.
    const DIAG_PERIOD: Duration = Duration::from_secs(1);
    let mut last_diag: Option<(Instant, crate::supervisor::Level)> = None;
    const CAP: usize = 256;
    let mut gate = CommandGate::default();
    let mut woke: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        if let Some(w) = woke {
            out.longest_pass_us = out.longest_pass_us.max(micros(w.elapsed()));
        }
        let deadline = gate.deadline(next_tick);
        let wait = deadline.saturating_duration_since(Instant::now());
        // Wake at least every 100 ms to notice `stop`.
        poll.poll(&mut events, Some(wait.min(Duration::from_millis(100))))?;
        woke = Some(Instant::now());
        // Drain everything on every wake: edge-triggered readiness is only a
        // hint, and measurements must be current before a command is decided.
        // Arrivals on both clocks: the monotonic one ages the input, system
        // time judges a stamp that arrives after a newer one.
        if let Some(c) = &clock_sub {
            while let Ok(Some((m, _))) = c.take() {
                let ns = m.clock.to_ns();
                if sim_ns.is_some_and(|prev| ns < prev - 1_000_000_000) {
                    // The simulation was reset: every input held is from
                    // a future that will not come. Start afresh.
                    eprintln!(
                        "rollguard node: /clock went back {:.3} s (simulation reset); inputs cleared",
                        (sim_ns.unwrap_or(ns) - ns) as f64 * 1e-9
                    );
                    sup = make_supervisor()?;
                }
                sim_ns = Some(ns);
            }
        }
        if sim_time && sim_ns.is_none() {
            // No simulated time yet: nothing can be aged, nothing decided.
            drain(&odom_sub, &mut sup, Input::Odometry, CAP, |_, _| {});
            drain(&imu_sub, &mut sup, Input::Imu, CAP, |_, _| {});
            match &cmd_sub {
                CmdSub::Stamped(sub) => drain(sub, &mut sup, Input::Command, CAP, |_, _| {}),
                CmdSub::Plain(sub) => drain(sub, &mut sup, Input::Command, CAP, |_, _| {}),
            };
            if Instant::now() >= next_tick {
                next_tick = Instant::now() + period;
            }
            continue;
        }
        // Both clocks: the simulator's under use_sim_time, else the
        // monotonic one for arrivals and system time for stamps.
        let arrival = || match sim_ns {
            Some(ns) if sim_time => Now::same(ns),
            _ => Now {
                mono_ns: wall_mono_ns(),
                ros_ns: now_ns(),
            },
        };
        drain(&odom_sub, &mut sup, Input::Odometry, CAP, |s, m| {
            let _ = s.on_odometry_at(arrival(), stamp_of(m.header.stamp), &m.twist.twist);
        });
        drain(&imu_sub, &mut sup, Input::Imu, CAP, |s, m| {
            let _ = s.on_imu_message_at(arrival(), stamp_of(m.header.stamp), &m);
        });
        let new_cmds = match &cmd_sub {
            CmdSub::Stamped(sub) => drain(sub, &mut sup, Input::Command, CAP, |s, m| {
                last_frame = m.header.frame_id.clone();
                let _ = s.on_command_at(arrival(), stamp_of(m.header.stamp), &m.twist);
            }),
            CmdSub::Plain(sub) => drain(sub, &mut sup, Input::Command, CAP, |s, m| {
                let _ = s.on_command_at(arrival(), None, &m);
            }),
        };
        let now = Instant::now();
        let timer_due = now >= next_tick;
        if !gate.decide(now, new_cmds > 0, timer_due) {
            continue;
        }
        if timer_due {
            out.timer_ticks += 1;
            next_tick += period;
            let now = Instant::now();
            if next_tick < now {
                // Fell behind: skip the periods already past, do not burst.
                let behind = now.duration_since(next_tick).as_secs_f64();
                out.missed_ticks += (behind / period.as_secs_f64()) as u64 + 1;
                next_tick = now + period;
            }
        }
        if let Some(tf) = &tf_sub {
            while let Ok(Some((m, _))) = tf.take() {
                for t in m.transforms.iter().take(crate::mount::MAX_FRAMES) {
                    let r = &t.transform.rotation;
                    tree.insert(&t.header.frame_id, &t.child_frame_id, [r.x, r.y, r.z, r.w]);
                }
                if sup.needs_imu_mount() {
                    if let Some(q) = tree.rotation(crate::supervisor::BODY_FRAME, sup.imu_frame()) {
                        sup.set_imu_mount_from_tf(q);
                        eprintln!(
                            "rollguard node: IMU mount from tf_static: {} -> {} = [{:.4}, {:.4}, {:.4}, {:.4}] (x, y, z, w)",
                            crate::supervisor::BODY_FRAME,
                            sup.imu_frame(),
                            q[0],
                            q[1],
                            q[2],
                            q[3]
                        );
                    }
                }
            }
        }
        // Services and parameters on the timer's ticks only (50 Hz): a
        // command flood must not multiply their cost.
        if timer_due {
            serve_enable(&enable_srv, &node);
            serve_enable(&toggle_srv, &node);
            if life.serve(arrival().ros_ns) {
                sup.set_active(life.state == State::Active);
            }
            let asked = requested(&node, start);
            if asked != last_requested {
                if asked.enabled != sup.enabled() {
                    sup.set_enabled(asked.enabled);
                    eprintln!(
                        "rollguard node: {}",
                        if asked.enabled {
                            "enabled: commands are monitored"
                        } else {
                            "DISABLED: commands pass unchanged"
                        }
                    );
                }
                if asked.settings != last_requested.settings {
                    match sup.request_settings(asked.settings) {
                        Ok(()) => eprintln!(
                            "rollguard node: mode {}, rho_max {} asked for; in force once the command source is idle and the output zero",
                            asked.settings.mode.as_str(),
                            asked.settings.rho_max
                        ),
                        Err(e) => eprintln!("rollguard node: settings refused: {e:?}"),
                    }
                }
                last_requested = asked;
            }
        }
        let now = arrival();
        let tick = sup.tick(now);
        out.ticks += 1;
        let stamp = Time::from_ns(now.ros_ns);
        let publishing = Instant::now();
        if let Some(cmd) = tick.publish {
            let twist = Twist::planar(cmd.v_mps, cmd.w_radps);
            let ok = match &cmd_pub {
                CmdPub::Stamped(p) => p
                    .publish(TwistStamped {
                        header: Header {
                            stamp,
                            // The command's own frame; a Twist has none,
                            // and commands are in the body frame (REP-105).
                            frame_id: if last_frame.is_empty() {
                                "base_link".into()
                            } else {
                                last_frame.clone()
                            },
                        },
                        twist,
                    })
                    .is_ok(),
                CmdPub::Plain(p) => p.publish(twist).is_ok(),
            };
            if ok {
                out.commands += 1;
            } else {
                out.failed += 1;
            }
        }
        if state_pub.publish(state_msg(&tick, stamp)).is_err() {
            out.failed += 1;
        }
        let diag_due = match last_diag {
            None => true,
            Some((at, level)) => level != tick.level || at.elapsed() >= DIAG_PERIOD,
        };
        if diag_due {
            last_diag = Some((Instant::now(), tick.level));
            if diag_pub
                .publish(diagnostics_msg(
                    &tick,
                    &sup,
                    &out,
                    &node_settings.name,
                    stamp,
                ))
                .is_err()
            {
                out.failed += 1;
            }
            out.longest_pass_us = 0;
        }
        out.publish_us += micros(publishing.elapsed());
    }
    Ok(out)
}

/// `d` in whole microseconds, saturating.
fn micros(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_flood_is_decided_at_most_once_per_interval_and_none_is_left_waiting() {
        // Issue 10: 10 kHz of commands made the node decide (and publish
        // twice) on nearly every one, and the loop fell whole timer periods
        // behind. Simulated: commands every 0.1 ms for 1 s, the loop waking
        // on each, the timer at 50 Hz.
        let t0 = Instant::now();
        let period = Duration::from_millis(20);
        let mut gate = CommandGate::default();
        let mut next_tick = t0 + period;
        let (mut decisions, mut last_decision) = (0u32, t0);
        let mut waited_longest = Duration::ZERO;
        let mut waiting_since: Option<Instant> = None;
        for k in 1..=10_000u32 {
            let now = t0 + Duration::from_micros(100) * k;
            waiting_since.get_or_insert(now);
            let timer_due = now >= next_tick;
            if timer_due {
                next_tick += period;
            }
            if gate.decide(now, true, timer_due) {
                decisions += 1;
                last_decision = now;
                if let Some(since) = waiting_since.take() {
                    waited_longest = waited_longest.max(now - since);
                }
            }
            if gate.pending {
                assert!(gate.deadline(next_tick) <= last_decision + COMMAND_DECISION_INTERVAL);
            }
        }
        // 500 command decisions a second at most (timer ticks coincide).
        assert!(
            (490..=510).contains(&decisions),
            "{decisions} decisions in 1 s"
        );
        assert!(
            waited_longest <= COMMAND_DECISION_INTERVAL,
            "{waited_longest:?}"
        );
        // A lone command after a quiet spell is decided at once.
        let later = t0 + Duration::from_secs(2);
        assert!(gate.decide(later, true, false));
        // The timer decides whatever the gate says.
        assert!(gate.decide(later + Duration::from_micros(10), false, true));
        assert!(!gate.decide(later + Duration::from_micros(20), false, false));
    }

    #[test]
    fn relative_topics_in_the_root_namespace_have_one_slash() {
        assert_eq!(resolve_topic("/", "cmd_vel_in"), "/cmd_vel_in");
        assert_eq!(resolve_topic("/", "rollguard/state"), "/rollguard/state");
        assert_eq!(resolve_topic("/husky", "odom"), "/husky/odom");
        assert_eq!(resolve_topic("/husky/", "odom"), "/husky/odom");
        assert_eq!(resolve_topic("/husky", "/diagnostics"), "/diagnostics");
    }

    #[test]
    fn domain_comes_from_the_setting_then_the_environment_then_zero() {
        assert_eq!(domain_id(Some(7), Some("3")), Ok(7));
        assert_eq!(domain_id(None, Some("3")), Ok(3));
        assert_eq!(domain_id(None, Some("")), Ok(0));
        assert_eq!(domain_id(None, None), Ok(0));
        assert!(domain_id(None, Some("abc")).is_err());
        assert!(domain_id(None, Some("300")).is_err());
    }
}
