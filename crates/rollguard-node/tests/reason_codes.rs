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
    // Every one the core has (`Reason::CODES`), so a new reason cannot
    // be left out of the .msg.
    codes.extend(rollguard_core::Reason::CODES);
    for code in codes {
        assert!(
            MSG.contains(&format!("\"{code}\"")),
            "reason code {code} is not documented in MonitorState.msg"
        );
    }
}
