//! rollguard-sim's scenario parser (`Scenario::parse`, validation and the
//! expansion into trials) on arbitrary text; the check is
//! fuzz/checks/scenario_toml.rs.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks/scenario_toml.rs"]
mod check;

fuzz_target!(|data: &[u8]| check::check(data));
