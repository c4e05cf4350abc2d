//! The check behind the `scenario_toml` fuzz target, shared with the
//! stable corpus replay in crates/rollguard-sim/tests/fuzz_corpus.rs: no
//! panic, bounded work, an accepted scenario has trials.

/// Panics (the fuzzer's finding) when an accepted scenario has no trials or
/// more than the cap.
pub fn check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = rollguard_sim::scenario::Scenario::parse("fuzz.toml", text) {
        assert!(!s.trials.is_empty());
        assert!(s.trials.len() <= rollguard_sim::scenario::MAX_TRIALS);
    }
}
