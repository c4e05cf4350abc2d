//! The committed corpora of this crate's fuzz targets (scenario_toml), replayed
//! through the very checks the fuzzer runs (fuzz/checks/), on stable in
//! `cargo test`: CI checks them without a nightly coverage build of this
//! crate's dependencies (fuzz/Cargo.toml, feature `sim-node`).

#[path = "../../../fuzz/checks/scenario_toml.rs"]
mod scenario_toml;

/// Every input of `fuzz/corpus/TARGET`, with its file name; a corpus that is
/// missing or empty fails the test (it is committed beside the code).
fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut inputs: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("corpus {} unreadable: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("corpus entry").path();
            let bytes = std::fs::read(&path)
                .unwrap_or_else(|e| panic!("{} unreadable: {e}", path.display()));
            (path.display().to_string(), bytes)
        })
        .collect();
    inputs.sort();
    assert!(!inputs.is_empty(), "corpus {} is empty", dir.display());
    inputs
}

/// Runs `check` on every input, naming the one that fails.
fn replay(target: &str, check: fn(&[u8])) {
    for (name, bytes) in corpus(target) {
        if std::panic::catch_unwind(|| check(&bytes)).is_err() {
            panic!("{target}: the committed input {name} fails its fuzz check");
        }
    }
}

#[test]
fn every_committed_scenario_toml_input_passes_its_fuzz_check() {
    replay("scenario_toml", scenario_toml::check);
}
