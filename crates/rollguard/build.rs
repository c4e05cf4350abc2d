//! Stamps the binary with the git commit it was built from
//! (`ROLLGUARD_GIT_COMMIT`, absent outside a git checkout), so that campaign
//! shards can tell the binaries that ran them apart.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    let s = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !s.trim().is_empty()).then(|| s.trim().to_string())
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
