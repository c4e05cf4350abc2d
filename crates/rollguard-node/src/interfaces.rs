//! The `interfaces` guard. rustdds 0.11 uses every non-loopback interface
//! that has an address (its unicast locators) and every multicast-capable
//! one (its SPDP joins), and has no option to choose (its builder's
//! `only_networks` is an unimplemented placeholder). So rollguard enforces
//! `[node] interfaces` the only way it can without patching rustdds: before
//! it creates any DDS entity it lists the machine's interfaces and refuses to
//! start if DDS would use one that is not allowed. Confine the node with a
//! network namespace (or a container) whose interfaces are the allowed ones.
//!
//! rustdds never uses loopback, so `lo` cannot be the only interface: two
//! DDS participants on one machine need at least one non-loopback interface
//! between them (the tests use a veth pair inside a private namespace).

/// Why the node may not start on this machine.
#[derive(Debug, thiserror::Error)]
pub enum InterfaceError {
    /// The interfaces could not be listed.
    #[error("cannot list network interfaces: {0}")]
    List(#[from] std::io::Error),
    /// DDS would use an interface that is not allowed.
    #[error(
        "`node.interfaces` allows [{allowed}] but DDS (rustdds, which cannot be told which \
         interfaces to use) would also use [{extra}]; run the node in a network namespace or \
         container that has only the allowed interfaces"
    )]
    NotAllowed {
        /// The allowed list.
        allowed: String,
        /// The interfaces DDS would use beyond it.
        extra: String,
    },
    /// DDS has no interface at all.
    #[error(
        "no non-loopback interface has an address; rustdds does not use loopback, so DDS could \
         reach no one"
    )]
    NoneUsable,
}

/// The non-loopback interfaces with an address: the ones rustdds uses.
pub fn dds_interfaces() -> Result<Vec<String>, InterfaceError> {
    let mut names: Vec<String> = if_addrs::get_if_addrs()?
        .into_iter()
        .filter(|i| !i.is_loopback())
        .map(|i| i.name)
        .collect();
    names.sort();
    names.dedup();
    Ok(names)
}

/// Checks that DDS would use only `allowed` interfaces (empty: any) and
/// at least one interface; returns the ones it will use.
pub fn check(allowed: &[String]) -> Result<Vec<String>, InterfaceError> {
    let used = dds_interfaces()?;
    if used.is_empty() {
        return Err(InterfaceError::NoneUsable);
    }
    if allowed.is_empty() {
        return Ok(used);
    }
    let extra: Vec<&String> = used.iter().filter(|u| !allowed.contains(u)).collect();
    if !extra.is_empty() {
        return Err(InterfaceError::NotAllowed {
            allowed: allowed.join(", "),
            extra: extra
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    Ok(used)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_allow_list_without_this_machines_interfaces_is_refused() {
        // Whatever this machine has, an interface of this name it has not.
        let allowed = vec!["rg-none0".to_string()];
        match check(&allowed) {
            Err(InterfaceError::NotAllowed { extra, .. }) => assert!(!extra.is_empty()),
            Err(InterfaceError::NoneUsable) => {} // a loopback-only sandbox
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
}
