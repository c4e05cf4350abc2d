//! The check behind the `node_toml` fuzz target, shared with the stable
//! corpus replay in crates/rollguard-node/tests/fuzz_corpus.rs: the input is
//! the body of `[node]`; no panic, and accepted settings make a supervisor.

/// Panics (the fuzzer's finding) when accepted settings are refused.
pub fn check(data: &[u8]) {
    let Ok(body) = std::str::from_utf8(data) else {
        return;
    };
    let text = format!("[node]\n{body}");
    if let Ok(f) = rollguard_config::parse_monitor_file("fuzz.toml", &text) {
        let husky = rollguard_core::presets::husky();
        assert!(
            rollguard_node::supervisor::Supervisor::new(husky, f.monitor, &f.node, 0).is_ok(),
            "accepted node settings are refused by the supervisor: {:?}",
            f.node
        );
    }
}
