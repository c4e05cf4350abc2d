//! The node table of a monitor file (`[node]`, its topics and timeouts) on
//! arbitrary text; the check is fuzz/checks/node_toml.rs.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks/node_toml.rs"]
mod check;

fuzz_target!(|data: &[u8]| check::check(data));
