//! What the binary's integration tests share: running `rollguard` as a
//! user does and reading its JSON.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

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

/// A tiny scenario: the paper's Husky on 40°, one command (1 m/s, 2 rad/s)
/// for three quarters of a rotation, 2 trials; the unmonitored run rolls
/// in trial 1 and the monitored ones intervene.
pub fn tiny(seed: u64) -> String {
    let paper = include_str!("../../../../scenarios/paper-40deg.toml");
    let mut out = String::new();
    for line in paper.lines() {
        let line = match line {
            l if l.starts_with("name = \"paper-40deg\"") => "name = \"tiny\"".to_string(),
            l if l.starts_with("seed = ") => format!("seed = {seed}"),
            l if l.starts_with("commands = ") => "commands = [[1.0, 2.0]]".to_string(),
            l if l.starts_with("trials_per_command = ") => "trials_per_command = 2".to_string(),
            l if l.starts_with("rotations = ") => "rotations = 0.75".to_string(),
            l => l.to_string(),
        };
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// A file's text; panics naming it.
pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// summary.json without the fields that time the work (README: Sharded
/// campaigns): per mode cpu_s and real_time_factor_per_core, and `timing`.
pub fn untimed_summary(dir: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    for (_, m) in v["modes"].as_object_mut().unwrap() {
        let m = m.as_object_mut().unwrap();
        m.remove("cpu_s").unwrap();
        m.remove("real_time_factor_per_core").unwrap();
    }
    v
}

/// runs.csv without its wall_s column.
pub fn untimed_csv(dir: &Path) -> Vec<Vec<String>> {
    let text = read(&dir.join("runs.csv"));
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_s").unwrap();
    text.lines()
        .map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            f.remove(wall);
            f
        })
        .collect()
}

/// The path of a shared Husky log, if it is on this machine.
pub fn husky_log(name: &str) -> Option<String> {
    let dir = match std::env::var_os("ROLLGUARD_SHARED_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let p = dir.join("husky-drive").join(name);
    if p.exists() {
        Some(p.display().to_string())
    } else {
        eprintln!(
            "SKIPPED: {} not found (the shared Husky data is absent on this machine; set ROLLGUARD_SHARED_DATA to its data folder)",
            p.display()
        );
        None
    }
}
