//! The committed corpora of this crate's fuzz targets (scenario_toml), replayed
//! through the very checks the fuzzer runs (fuzz/checks/), on stable in
//! `cargo test`: CI checks them without a nightly coverage build of this
//! crate's dependencies (fuzz/Cargo.toml, feature `sim-node`).

#[path = "../../../fuzz/checks/scenario_toml.rs"]
mod scenario_toml;

#[path = "../../../fuzz/checks/corpus.rs"]
mod corpus;
use corpus::replay;

#[test]
fn every_committed_scenario_toml_input_passes_its_fuzz_check() {
    replay("scenario_toml", scenario_toml::check);
}
