//! The MonitorState schema a bag carries is the ament package's `.msg` file,
//! read from disk here (not through the crate's `include_str!`), so a bag
//! and `colcon build --packages-select rollguard_msgs` agree on the type.

use std::path::{Path, PathBuf};

use rollguard_bag::msgs::{self, MONITOR_STATE_MSG};
use rollguard_bag::{read_bag_with_topics, BagWriter};

fn msg_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros/rollguard_msgs/msg/MonitorState.msg")
}

const SEP: &str =
    "================================================================================\n";

#[test]
fn a_written_bag_embeds_the_ament_packages_monitor_state_msg_verbatim() {
    let path = msg_file();
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    assert_eq!(
        MONITOR_STATE_MSG,
        text,
        "the crate's copy of {}",
        path.display()
    );

    let dir = std::env::temp_dir().join(format!("rollguard-bag-msg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag_path = dir.join("state.mcap");
    let mut bag = BagWriter::create(&bag_path).unwrap();
    bag.add_topic("/rollguard/state", &msgs::monitor_state_type())
        .unwrap();
    let state = msgs::MonitorState {
        safety_class: "safeable",
        action: "pass",
        limit_scale: 1.0,
        peak_index: 0.25,
        peak_side: "left",
        output_peak_index: 0.25,
        index_now: 0.125,
        margin: 0.55,
        time_to_limit_s: f64::NAN,
        reason_code: "safeable",
        reason: "safe",
        command_in: (0.5, 0.25),
        command_out: (0.5, 0.25),
    };
    bag.write(
        "/rollguard/state",
        1.0,
        &msgs::encode_monitor_state(1.0, &state),
    )
    .unwrap();
    bag.finish().unwrap();
    let (read, topics) = read_bag_with_topics(&bag_path).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(read.len(), 1);
    assert_eq!(topics.len(), 1);
    let t = &topics[0];
    assert_eq!(t.type_name, "rollguard_msgs/msg/MonitorState");

    // The .msg text exactly, then each dependency once, in rosbag2's layout.
    let deps = t
        .definition
        .strip_prefix(text.as_str())
        .unwrap_or_else(|| panic!("the schema does not start with {}", path.display()));
    let sections: Vec<&str> = deps.split(SEP).skip(1).collect();
    assert!(deps.starts_with(SEP), "{deps}");
    let names: Vec<&str> = sections
        .iter()
        .map(|s| s.lines().next().unwrap_or(""))
        .collect();
    assert_eq!(
        names,
        [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Twist",
            "MSG: geometry_msgs/Vector3"
        ]
    );
}

#[test]
fn every_monitor_state_field_has_a_comment_above_it() {
    // Each field is documented (units, values) for `ros2 interface show`.
    let mut commented = false;
    let mut fields = 0;
    for line in MONITOR_STATE_MSG.lines() {
        let line = line.trim();
        if line.starts_with('#') {
            commented = true;
        } else if line.is_empty() {
            continue;
        } else {
            assert!(commented, "no comment above `{line}`");
            commented = false;
            fields += 1;
        }
    }
    assert_eq!(fields, 14);
}
