//! What the binary's integration tests share: running `rollguard` as a
//! user does and reading its JSON.
#![allow(dead_code)]

use std::process::Command;

/// Runs the built binary with `args`: (exit code, stdout, stderr).
pub fn rollguard(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rollguard"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Parses one JSON document printed on stdout.
pub fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}
