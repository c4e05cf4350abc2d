//! The ROS 2 managed-node lifecycle (design article "Managed nodes";
//! lifecycle_msgs), as nav2_lifecycle_manager and `ros2 lifecycle` drive
//! it: the primary states and the transitions between them, with no DDS in
//! this file. The node serves `~/change_state`, `~/get_state`,
//! `~/get_available_states` and `~/get_available_transitions`, and
//! publishes `~/transition_event`.
//!
//! What each state means for the monitor: only `active` forwards commands.
//! Leaving `active` (deactivate, shutdown) is a command source going idle:
//! the controlled stop goes out, then zero for `idle_zero_s`, then nothing
//! ([`crate::supervisor::Supervisor::set_active`]).

/// A primary state; the value is lifecycle_msgs/State's id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// `unconfigured` (1).
    Unconfigured = 1,
    /// `inactive` (2).
    Inactive = 2,
    /// `active` (3).
    Active = 3,
    /// `finalized` (4).
    Finalized = 4,
}

impl State {
    /// lifecycle_msgs/State's label.
    pub fn label(self) -> &'static str {
        match self {
            State::Unconfigured => "unconfigured",
            State::Inactive => "inactive",
            State::Active => "active",
            State::Finalized => "finalized",
        }
    }

    /// Every primary state, for `~/get_available_states`.
    pub const ALL: [State; 4] = [
        State::Unconfigured,
        State::Inactive,
        State::Active,
        State::Finalized,
    ];
}

/// A transition the node accepts: lifecycle_msgs/Transition's id and label,
/// where it starts and where it goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// `Transition.TRANSITION_*`.
    pub id: u8,
    /// Its label (`ros2 lifecycle set NODE LABEL`).
    pub label: &'static str,
    /// Start state.
    pub from: State,
    /// Goal state.
    pub to: State,
}

/// Every transition between primary states (lifecycle_msgs/Transition ids:
/// CONFIGURE 1, CLEANUP 2, ACTIVATE 3, DEACTIVATE 4, UNCONFIGURED_SHUTDOWN
/// 5, INACTIVE_SHUTDOWN 6, ACTIVE_SHUTDOWN 7).
pub const TRANSITIONS: [Transition; 7] = [
    Transition {
        id: 1,
        label: "configure",
        from: State::Unconfigured,
        to: State::Inactive,
    },
    Transition {
        id: 2,
        label: "cleanup",
        from: State::Inactive,
        to: State::Unconfigured,
    },
    Transition {
        id: 3,
        label: "activate",
        from: State::Inactive,
        to: State::Active,
    },
    Transition {
        id: 4,
        label: "deactivate",
        from: State::Active,
        to: State::Inactive,
    },
    Transition {
        id: 5,
        label: "shutdown",
        from: State::Unconfigured,
        to: State::Finalized,
    },
    Transition {
        id: 6,
        label: "shutdown",
        from: State::Inactive,
        to: State::Finalized,
    },
    Transition {
        id: 7,
        label: "shutdown",
        from: State::Active,
        to: State::Finalized,
    },
];

/// The transition a `~/change_state` request asks for from `from`: by id,
/// or by label when the id is 0 (as rclcpp accepts). `None` when it does
/// not start there (the service then answers `success = false`).
pub fn requested(from: State, id: u8, label: &str) -> Option<Transition> {
    TRANSITIONS.into_iter().find(|t| {
        t.from == from
            && if id == 0 {
                t.label == label
            } else {
                t.id == id
            }
    })
}

/// The transitions that start at `from`.
pub fn available(from: State) -> impl Iterator<Item = Transition> {
    TRANSITIONS.into_iter().filter(move |t| t.from == from)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_managed_path_is_configure_then_activate_and_back() {
        let t = requested(State::Unconfigured, 1, "").unwrap();
        assert_eq!(t.to, State::Inactive);
        let t = requested(State::Inactive, 3, "").unwrap();
        assert_eq!(t.to, State::Active);
        assert_eq!(requested(State::Active, 4, "").unwrap().to, State::Inactive);
        // Shutdown from each primary state has its own id.
        assert_eq!(
            requested(State::Active, 7, "").unwrap().to,
            State::Finalized
        );
        assert_eq!(requested(State::Unconfigured, 0, "shutdown").unwrap().id, 5);
    }

    #[test]
    fn a_transition_that_does_not_start_here_is_refused() {
        assert_eq!(
            requested(State::Unconfigured, 3, ""),
            None,
            "activate before configure"
        );
        assert_eq!(requested(State::Active, 1, ""), None);
        assert_eq!(requested(State::Finalized, 0, "configure"), None);
        assert_eq!(requested(State::Inactive, 0, "fly"), None);
        assert_eq!(available(State::Finalized).count(), 0);
        assert_eq!(
            available(State::Inactive)
                .map(|t| t.label)
                .collect::<Vec<_>>(),
            ["cleanup", "activate", "shutdown"]
        );
    }
}
