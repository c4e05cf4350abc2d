//! Replaying a committed corpus through its check on stable, for the
//! crates' `tests/fuzz_corpus.rs` (included there by path; the crate's
//! manifest directory is two levels below the repository root).

/// Every input of `fuzz/corpus/TARGET`, with its file name; a corpus that is
/// missing or empty fails the test (it is committed beside the code).
pub fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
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
pub fn replay(target: &str, check: fn(&[u8])) {
    for (name, bytes) in corpus(target) {
        if std::panic::catch_unwind(|| check(&bytes)).is_err() {
            panic!("{target}: the committed input {name} fails its fuzz check");
        }
    }
}
