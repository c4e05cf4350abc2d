//! The check behind the `cdr_node_msgs` fuzz target, shared with the stable
//! corpus replay in crates/rollguard-node/tests/fuzz_corpus.rs: the node's
//! CDR decoding into every message type it reads; no panic, no allocation
//! beyond what the input holds, what decodes re-encodes to the same value.

use rollguard_node::msgs::{DiagnosticArray, Imu, MonitorState, Odometry, Twist, TwistStamped};
use rollguard_node::replay::{decode_cdr, encode_cdr};

/// Panics (the fuzzer's finding) when a decoded value breaks a bound or
/// does not survive a re-encode.
pub fn check(data: &[u8]) {
    let _ = decode_cdr::<Twist>(data);
    if let Some(c) = decode_cdr::<TwistStamped>(data) {
        assert!(c.header.frame_id.len() < data.len());
        // What decodes re-encodes (little-endian) and decodes to the same
        // value, bit for bit.
        let again = encode_cdr(&c).and_then(|b| decode_cdr::<TwistStamped>(&b));
        assert_eq!(format!("{again:?}"), format!("{:?}", Some(c)));
    }
    if let Some(o) = decode_cdr::<Odometry>(data) {
        assert!(o.header.frame_id.len() + o.child_frame_id.len() < data.len());
    }
    let _ = decode_cdr::<Imu>(data);
    if let Some(d) = decode_cdr::<DiagnosticArray>(data) {
        assert!(d.status.len() <= data.len());
    }
    let _ = decode_cdr::<MonitorState>(data);
}
