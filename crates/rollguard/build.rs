//! Stamps the binary with the git commit it was built from
//! (`ROLLGUARD_GIT_COMMIT`, absent outside a git checkout), so that campaign
//! shards can tell the binaries that ran them apart, and with a hash of
//! the uncommitted changes to what goes into it (`ROLLGUARD_GIT_DIRTY`),
//! because a binary built before its commit said it was the commit before:
//! the 10,000-run campaign of 2026-12-18 was first started with a binary
//! stamped 66b63c4 that held b1ed2d3's code.

use std::process::Command;

/// What the binary is built from, relative to the workspace root: the
/// crates, the files they `include_str!`, the manifests.
const INPUTS: &[&str] = &[
    "crates",
    "platforms",
    "scenarios",
    "ros",
    "Cargo.toml",
    "Cargo.lock",
];

fn git_bytes(args: &[&str]) -> Option<Vec<u8>> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then_some(out.stdout)
}

fn git(args: &[&str]) -> Option<String> {
    let s = String::from_utf8(git_bytes(args)?).ok()?;
    (!s.trim().is_empty()).then(|| s.trim().to_string())
}

/// FNV-1a, 64 bits: a stable name for a set of changes, not a secret.
fn fnv1a64(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// A hash of the tracked changes against HEAD and of the untracked files
/// under [`INPUTS`], or `None` where there are none.
fn dirty_hash(root: &str) -> Option<String> {
    let mut diff_args = vec!["-C", root, "diff", "HEAD", "--no-ext-diff", "--"];
    diff_args.extend_from_slice(INPUTS);
    let diff = git_bytes(&diff_args)?;
    let mut others_args = vec![
        "-C",
        root,
        "ls-files",
        "--others",
        "--exclude-standard",
        "--",
    ];
    others_args.extend_from_slice(INPUTS);
    let others = git_bytes(&others_args)?;
    if diff.is_empty() && others.is_empty() {
        return None;
    }
    let mut contents = Vec::new();
    for name in String::from_utf8_lossy(&others).lines() {
        contents.extend_from_slice(name.as_bytes());
        contents.extend(std::fs::read(format!("{root}/{name}")).unwrap_or_default());
    }
    Some(format!("{:016x}", fnv1a64(&[&diff, &others, &contents])))
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    // Outside a checkout (a source tarball) the commit may be given.
    println!("cargo:rerun-if-env-changed=ROLLGUARD_GIT_COMMIT");
    if std::env::var_os("ROLLGUARD_GIT_COMMIT").is_some() {
        return;
    }
    let Some(commit) = git(&["rev-parse", "HEAD"]) else {
        return;
    };
    println!("cargo:rustc-env=ROLLGUARD_GIT_COMMIT={commit}");
    if let Some(root) = git(&["rev-parse", "--show-toplevel"]) {
        if let Some(hash) = dirty_hash(&root) {
            println!("cargo:rustc-env=ROLLGUARD_GIT_DIRTY={hash}");
        }
        // Rerun when any input changes, so the hash follows the tree
        // (cargo scans a directory's files).
        for input in INPUTS {
            println!("cargo:rerun-if-changed={root}/{input}");
        }
    }
    // Rebuild when HEAD moves: HEAD itself, the branch it names, and the
    // packed refs (a worktree's HEAD and the shared refs live apart).
    let mut watch = vec!["HEAD".to_string(), "packed-refs".to_string()];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        watch.push(branch);
    }
    for w in watch {
        // A watched path that does not exist would rerun this every build.
        if let Some(p) = git(&["rev-parse", "--git-path", &w]) {
            if std::path::Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
}
