//! Every reason code the node can put on `rollguard/state` is documented in
//! the `.msg` a ROS user reads (`ros2 interface show`), so the list there
//! cannot fall behind the code's.

use rollguard_node::supervisor::{Input, InputFault};

const MSG: &str = include_str!("../../../ros/rollguard_msgs/msg/MonitorState.msg");

#[test]
fn every_reason_code_is_documented_in_the_monitor_state_msg() {
    let faults = [
        InputFault::Missing(Input::Command),
        InputFault::Missing(Input::Odometry),
        InputFault::Missing(Input::Imu),
        InputFault::Stale {
            input: Input::Command,
            age_s: 1.0,
        },
        InputFault::Stale {
            input: Input::Odometry,
            age_s: 1.0,
        },
        InputFault::Stale {
            input: Input::Imu,
            age_s: 1.0,
        },
        InputFault::RejectedCommand,
        InputFault::Inactive,
    ];
    let mut codes: Vec<&str> = faults.iter().map(|f| f.code()).collect();
    codes.push("monitor_disabled");
    // The core's (rollguard_core::Reason::code), in the order it lists them.
    codes.extend([
        "safeable",
        "command_recoverable",
        "command_unrecoverable",
        "command_limited",
        "unrecoverable",
        "cannot_stop_on_slope",
        "drive_under_cg",
        "risk_lowering",
        "release_hold",
        "acceleration_limited",
        "non_finite_input",
        "out_of_range_input",
        "stale_state",
        "clock_went_backwards",
        "command_saturated",
        "command_refused",
        "paper_safeable",
        "paper_critical",
        "paper_unsafe",
        "paper_hold",
        "baseline_pass",
        "baseline_limited",
        "baseline_stopped",
    ]);
    for code in codes {
        assert!(
            MSG.contains(&format!("\"{code}\"")),
            "reason code {code} is not documented in MonitorState.msg"
        );
    }
}
