//! What this binary was built from, as `--version` prints it and campaign
//! shards record it.

/// The version, the git commit the binary was built from (if it was built
/// in a checkout), a hash of the uncommitted changes to its sources if
/// there were any (`+dirty.<hash>`), and the profile: `rollguard 0.1.0
/// (git 1a2b…, release)`. Campaign `merge` refuses partials whose builds
/// differ, so two builds of one commit with different uncommitted changes
/// must not say the same.
pub fn build_identity() -> String {
    let source = match (
        option_env!("ROLLGUARD_GIT_COMMIT"),
        option_env!("ROLLGUARD_GIT_DIRTY"),
    ) {
        (Some(c), Some(d)) => format!("git {c}+dirty.{d}"),
        (Some(c), None) => format!("git {c}"),
        (None, _) => "commit unknown".to_string(),
    };
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    format!(
        "rollguard {} ({source}, {profile})",
        env!("CARGO_PKG_VERSION")
    )
}
