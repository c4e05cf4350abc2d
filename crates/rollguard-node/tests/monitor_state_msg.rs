//! The CDR of `rollguard_msgs/msg/MonitorState` follows the ament package's
//! `.msg` file: a small decoder driven only by the schema text (the `.msg`
//! read from disk plus the dependency sections the bag writer appends)
//! walks the bytes the node's serde struct encodes, and those of the bag
//! writer's encoder, field by field. CDR carries no names, so a field moved,
//! dropped, added or retyped in either encoder, or in the `.msg`, misreads
//! these distinctive values or leaves bytes over. And the node's bytes lay
//! every field out where real ROS 2 (Jazzy's rclpy on the typesupport
//! `colcon build` generated from the `.msg`) put it in a committed fixture.

use std::collections::HashMap;
use std::path::Path;

use rollguard_node::msgs::{Header, MonitorState, Time, Twist, Vector3};
use rollguard_node::replay::encode_cdr;

/// One leaf value.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Int(i64),
    Uint(u64),
    Float(f64),
    Str(String),
}

/// (type, name) of each field of each type in a `ros2msg` schema.
fn parse_schema(text: &str, main: &str) -> HashMap<String, Vec<(String, String)>> {
    let sep = "=".repeat(80);
    let mut types = HashMap::new();
    for (i, section) in text.split(sep.as_str()).enumerate() {
        let mut lines = section
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim());
        let name = if i == 0 {
            main.to_string()
        } else {
            let first = lines.by_ref().find(|l| !l.is_empty()).unwrap();
            first.strip_prefix("MSG: ").unwrap().to_string()
        };
        let pkg = name.split('/').next().unwrap().to_string();
        let mut fields = Vec::new();
        for line in lines.filter(|l| !l.is_empty()) {
            let mut parts = line.split_whitespace();
            let ty = parts.next().unwrap();
            let field = parts.next().unwrap_or_else(|| panic!("`{line}` in {name}"));
            assert!(!field.contains('='), "constants are not handled: `{line}`");
            let ty = if is_primitive(ty) || ty.contains('/') {
                ty.replace("/msg/", "/")
            } else {
                format!("{pkg}/{ty}")
            };
            fields.push((ty, field.to_string()));
        }
        types.insert(name, fields);
    }
    types
}

fn is_primitive(ty: &str) -> bool {
    matches!(
        ty,
        "bool"
            | "byte"
            | "char"
            | "int8"
            | "uint8"
            | "int16"
            | "uint16"
            | "int32"
            | "uint32"
            | "int64"
            | "uint64"
            | "float32"
            | "float64"
            | "string"
    )
}

/// Little-endian CDR (XCDR1) after the 4-byte encapsulation header;
/// alignment is relative to the end of that header.
struct Reader<'a> {
    body: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> &[u8] {
        self.at = self.at.div_ceil(n) * n;
        let out = &self.body[self.at..self.at + n];
        self.at += n;
        out
    }

    fn value(&mut self, ty: &str) -> (usize, Value) {
        let size = match ty {
            "bool" | "byte" | "char" | "uint8" | "int8" => 1,
            "int16" | "uint16" => 2,
            "int32" | "uint32" | "float32" | "string" => 4,
            "int64" | "uint64" | "float64" => 8,
            _ => panic!("not a primitive: {ty}"),
        };
        let b = self.take(size).to_vec();
        let at = self.at - size;
        let v = match ty {
            "bool" | "byte" | "char" | "uint8" => Value::Uint(u64::from(b[0])),
            "int8" => Value::Int(i64::from(b[0] as i8)),
            "int16" => Value::Int(i64::from(i16::from_le_bytes([b[0], b[1]]))),
            "uint16" => Value::Uint(u64::from(u16::from_le_bytes([b[0], b[1]]))),
            "int32" => Value::Int(i64::from(i32::from_le_bytes(b.try_into().unwrap()))),
            "uint32" => Value::Uint(u64::from(u32::from_le_bytes(b.try_into().unwrap()))),
            "float32" => Value::Float(f64::from(f32::from_le_bytes(b.try_into().unwrap()))),
            "int64" => Value::Int(i64::from_le_bytes(b.try_into().unwrap())),
            "uint64" => Value::Uint(u64::from_le_bytes(b.try_into().unwrap())),
            "float64" => Value::Float(f64::from_le_bytes(b.try_into().unwrap())),
            _ => {
                let n = u32::from_le_bytes(b.try_into().unwrap()) as usize;
                let bytes = &self.body[self.at..self.at + n];
                self.at += n;
                assert_eq!(bytes.last(), Some(&0), "a CDR string ends in NUL");
                Value::Str(String::from_utf8(bytes[..n - 1].to_vec()).unwrap())
            }
        };
        (at, v)
    }
}

/// A leaf: its dotted path in the message, the offset of its first byte
/// in the CDR body, and its value.
type Leaf = (String, usize, Value);

/// Walks `ty` and pushes every leaf.
fn walk(
    types: &HashMap<String, Vec<(String, String)>>,
    ty: &str,
    prefix: &str,
    r: &mut Reader<'_>,
    out: &mut Vec<Leaf>,
) {
    let (base, len) = match ty.split_once('[') {
        None => (ty, None),
        Some((base, rest)) => (base, Some(rest.trim_end_matches(']'))),
    };
    let count = match len {
        None => None,
        Some("") => Some(match r.value("uint32").1 {
            Value::Uint(n) => n as usize,
            v => panic!("{v:?}"),
        }),
        Some(n) => Some(n.parse().unwrap()),
    };
    let one = |r: &mut Reader<'_>, out: &mut Vec<Leaf>, path: String| {
        if is_primitive(base) {
            let (at, v) = r.value(base);
            out.push((path, at, v));
        } else {
            let fields = types
                .get(base)
                .unwrap_or_else(|| panic!("the schema has no section for {base}"));
            for (fty, name) in fields {
                walk(types, fty, &format!("{path}.{name}"), r, out);
            }
        }
    };
    match count {
        None => one(r, out, prefix.to_string()),
        Some(n) => {
            for i in 0..n {
                one(r, out, format!("{prefix}[{i}]"));
            }
        }
    }
}

/// Decodes `cdr` as `rollguard_msgs/msg/MonitorState` by the schema alone.
fn decode_by_schema(cdr: &[u8]) -> Vec<Leaf> {
    let msg_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros/rollguard_msgs/msg/MonitorState.msg");
    let msg = std::fs::read_to_string(&msg_path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", msg_path.display()));
    // The dependencies as the bag writer appends them (its own first part is
    // held equal to the file by rollguard-bag's tests).
    let schema = rollguard_bag::msgs::monitor_state_type().definition;
    let deps = schema.strip_prefix(msg.as_str()).unwrap();
    let types = parse_schema(&format!("{msg}{deps}"), "rollguard_msgs/MonitorState");
    assert_eq!(cdr[..2], [0, 1], "little-endian CDR");
    let mut r = Reader {
        body: &cdr[4..],
        at: 0,
    };
    let mut out = Vec::new();
    for (ty, name) in &types["rollguard_msgs/MonitorState"] {
        walk(&types, ty, name, &mut r, &mut out);
    }
    assert_eq!(r.at, r.body.len(), "bytes left over after the last field");
    out
}

fn expected(
    frame_id: &str,
    stamp: (i64, u64),
    command_in: [f64; 6],
    command_out: [f64; 6],
) -> Vec<(String, Value)> {
    let s = |x: &str| Value::Str(x.into());
    let f = Value::Float;
    let mut v: Vec<(String, Value)> = [
        ("header.stamp.sec", Value::Int(stamp.0)),
        ("header.stamp.nanosec", Value::Uint(stamp.1)),
        ("header.frame_id", s(frame_id)),
        ("safety_class", s("critical")),
        ("action", s("limit")),
        ("limit_scale", f(0.375)),
        ("peak_index", f(0.8125)),
        ("peak_side", s("front")),
        ("output_peak_index", f(0.6875)),
        ("index_now", f(0.4375)),
        ("margin", f(-0.0125)),
        ("time_to_limit_s", f(1.25)),
        ("reason_code", s("command_limited")),
        ("reason", s("the proposed command was limited")),
    ]
    .into_iter()
    .map(|(p, x)| (p.to_string(), x))
    .collect();
    let parts = [
        "linear.x",
        "linear.y",
        "linear.z",
        "angular.x",
        "angular.y",
        "angular.z",
    ];
    for (twist, c) in [("command_in", command_in), ("command_out", command_out)] {
        for (part, x) in parts.iter().zip(c) {
            v.push((format!("{twist}.{part}"), f(x)));
        }
    }
    v
}

/// Drops the offsets.
fn values(leaves: Vec<Leaf>) -> Vec<(String, Value)> {
    leaves.into_iter().map(|(p, _, v)| (p, v)).collect()
}

const COMMAND_IN: [f64; 6] = [1.5, -2.5, 3.5, -4.5, 5.5, -6.5];
const COMMAND_OUT: [f64; 6] = [0.75, -0.5, 0.25, -0.125, 0.0625, -0.03125];

/// The values of `tests/python/monitor_state_fixture.py`.
fn node_state() -> MonitorState {
    let twist = |c: [f64; 6]| Twist {
        linear: Vector3 {
            x: c[0],
            y: c[1],
            z: c[2],
        },
        angular: Vector3 {
            x: c[3],
            y: c[4],
            z: c[5],
        },
    };
    MonitorState {
        header: Header {
            stamp: Time {
                sec: 1_234_567,
                nanosec: 890_123_456,
            },
            frame_id: "odd_frame".into(),
        },
        safety_class: "critical".into(),
        action: "limit".into(),
        limit_scale: 0.375,
        peak_index: 0.8125,
        peak_side: "front".into(),
        output_peak_index: 0.6875,
        index_now: 0.4375,
        margin: -0.0125,
        time_to_limit_s: 1.25,
        reason_code: "command_limited".into(),
        reason: "the proposed command was limited".into(),
        command_in: twist(COMMAND_IN),
        command_out: twist(COMMAND_OUT),
    }
}

#[test]
fn the_nodes_monitor_state_cdr_is_the_msg_files_field_list() {
    let cdr = encode_cdr(&node_state()).unwrap();
    assert_eq!(
        values(decode_by_schema(&cdr)),
        expected(
            "odd_frame",
            (1_234_567, 890_123_456),
            COMMAND_IN,
            COMMAND_OUT
        )
    );
}

/// `tests/data/monitor_state_jazzy.cdr` is what ROS 2 Jazzy's rclpy wrote
/// for [`node_state`]'s values with the typesupport `colcon build` generated
/// from the `.msg` (`tests/ros_msgs_colcon.sh`, which also checks it).
#[test]
fn the_nodes_monitor_state_cdr_puts_every_field_where_ros_2_jazzy_does() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/monitor_state_jazzy.cdr");
    let jazzy = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let ours = encode_cdr(&node_state()).unwrap();
    assert_eq!(ours.len(), jazzy.len(), "encoded length");
    // Same path, offset and value for every leaf: byte-equal but for the
    // alignment padding, which Fast CDR leaves uninitialised.
    assert_eq!(decode_by_schema(&ours), decode_by_schema(&jazzy));
}

#[test]
fn the_bag_writers_monitor_state_cdr_is_the_msg_files_field_list() {
    let state = rollguard_bag::msgs::MonitorState {
        safety_class: "critical",
        action: "limit",
        limit_scale: 0.375,
        peak_index: 0.8125,
        peak_side: "front",
        output_peak_index: 0.6875,
        index_now: 0.4375,
        margin: -0.0125,
        time_to_limit_s: 1.25,
        reason_code: "command_limited",
        reason: "the proposed command was limited",
        command_in: (1.5, -6.5),
        command_out: (0.75, -0.03125),
    };
    let cdr = rollguard_bag::msgs::encode_monitor_state(12.5, &state);
    assert_eq!(
        values(decode_by_schema(&cdr)),
        expected(
            "base_link",
            (12, 500_000_000),
            [1.5, 0.0, 0.0, 0.0, 0.0, -6.5],
            [0.75, 0.0, 0.0, 0.0, 0.0, -0.03125]
        )
    );
}
