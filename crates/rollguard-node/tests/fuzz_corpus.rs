//! The committed corpora of this crate's fuzz targets (node_toml cdr_node_msgs), replayed
//! through the very checks the fuzzer runs (fuzz/checks/), on stable in
//! `cargo test`: CI checks them without a nightly coverage build of this
//! crate's dependencies (fuzz/Cargo.toml, feature `sim-node`).

#[path = "../../../fuzz/checks/cdr_node_msgs.rs"]
mod cdr_node_msgs;
#[path = "../../../fuzz/checks/corpus.rs"]
mod corpus;
#[path = "../../../fuzz/checks/node_toml.rs"]
mod node_toml;
use corpus::replay;

#[test]
fn every_committed_node_toml_input_passes_its_fuzz_check() {
    replay("node_toml", node_toml::check);
}

#[test]
fn every_committed_cdr_node_msgs_input_passes_its_fuzz_check() {
    replay("cdr_node_msgs", cdr_node_msgs::check);
}
