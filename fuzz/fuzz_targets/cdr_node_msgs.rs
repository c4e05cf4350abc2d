//! The node's CDR decoding (`rollguard_node::replay::decode_cdr`, rustdds's
//! codec into the node's serde message types: what replay and, through the
//! same types, the DDS node read) on arbitrary bytes; the check is
//! fuzz/checks/cdr_node_msgs.rs.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks/cdr_node_msgs.rs"]
mod check;

fuzz_target!(|data: &[u8]| check::check(data));
