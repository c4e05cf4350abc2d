//! Logs as calibration reads them: time, command, wheel speeds and a
//! ground-truth pose, from CSV through a column mapping. The mapping for the
//! Norlab DRIVE logs in `shared/data/husky-drive/` ships as [`ColumnMap::DRIVE`].

use std::collections::HashMap;

/// Which CSV column holds what.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnMap {
    /// Time stamp column.
    pub time: &'static str,
    /// Seconds per unit of the time column.
    pub time_unit_s: f64,
    /// Commanded speed, m/s.
    pub cmd_v: &'static str,
    /// Commanded turn rate, rad/s (REP-103).
    pub cmd_w: &'static str,
    /// Left wheel speed, rad/s of the wheel.
    pub wheel_left: &'static str,
    /// Right wheel speed, rad/s of the wheel.
    pub wheel_right: &'static str,
    /// Ground-truth orientation quaternion x, y, z, w.
    pub quat: [&'static str; 4],
    /// Ground-truth position x, y in the world frame, m.
    pub position: [&'static str; 2],
    /// Column that increments when a new ground-truth pose arrived (poses
    /// are held in between), if any.
    pub pose_index: Option<&'static str>,
    /// Step segmentation: the state column and the value marking a step.
    pub step_state: Option<(&'static str, &'static str)>,
    /// Step number column.
    pub step_id: Option<&'static str>,
}

impl ColumnMap {
    /// Norlab DRIVE (`t_ns` in nanoseconds, ICP poses at ~10 Hz held at
    /// 20 Hz, steps where `calib_state == "calib"`).
    pub const DRIVE: Self = Self {
        time: "t_ns",
        time_unit_s: 1e-9,
        cmd_v: "cmd_vel_x",
        cmd_w: "cmd_vel_omega",
        wheel_left: "meas_left_vel",
        wheel_right: "meas_right_vel",
        quat: ["icp_quat_x", "icp_quat_y", "icp_quat_z", "icp_quat_w"],
        position: ["icp_pos_x", "icp_pos_y"],
        pose_index: Some("icp_index"),
        step_state: Some(("calib_state", "calib")),
        step_id: Some("calib_step"),
    };
}

/// One row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time, s.
    pub t_s: f64,
    /// Commanded (v, w).
    pub cmd: (f64, f64),
    /// Wheel speeds (left, right), rad/s.
    pub wheels_radps: (f64, f64),
    /// Ground-truth yaw, rad (unwrapped later).
    pub yaw_rad: f64,
    /// Ground-truth position (x, y) in the world frame, m.
    pub position_m: (f64, f64),
    /// Ground-truth pose counter.
    pub pose_index: Option<i64>,
    /// Step number while a step runs.
    pub step: Option<i64>,
}

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Unreadable file.
    #[error("cannot read `{path}`: {source}")]
    Read {
        /// Path.
        path: String,
        /// Error.
        source: std::io::Error,
    },
    /// A required column is missing.
    #[error("`{path}`: no column `{column}` (header has: {header})")]
    MissingColumn {
        /// Path.
        path: String,
        /// The column.
        column: String,
        /// The header found.
        header: String,
    },
    /// A counter cell (step number, pose index) is not a whole number.
    #[error("`{path}` line {line}, column `{column}`: expected a whole number (a counter), found `{found}`")]
    NotWhole {
        /// Path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Column.
        column: String,
        /// The text.
        found: String,
    },
    /// A cell is not a number.
    #[error("`{path}` line {line}, column `{column}`: expected a number, found `{found}`")]
    BadNumber {
        /// Path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Column.
        column: String,
        /// The text.
        found: String,
    },
}

/// Reads a CSV log.
pub fn read_csv(path: &str, text: &str, map: &ColumnMap) -> Result<Vec<Row>, LogError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let index: HashMap<&str, usize> = header.iter().enumerate().map(|(i, h)| (*h, i)).collect();
    let col = |name: &str| -> Result<usize, LogError> {
        index
            .get(name)
            .copied()
            .ok_or_else(|| LogError::MissingColumn {
                path: path.into(),
                column: name.into(),
                header: header.join(","),
            })
    };
    let (ct, cv, cw, cl, cr) = (
        col(map.time)?,
        col(map.cmd_v)?,
        col(map.cmd_w)?,
        col(map.wheel_left)?,
        col(map.wheel_right)?,
    );
    let cq = [
        col(map.quat[0])?,
        col(map.quat[1])?,
        col(map.quat[2])?,
        col(map.quat[3])?,
    ];
    let cp = [col(map.position[0])?, col(map.position[1])?];
    let cpi = map.pose_index.map(col).transpose()?;
    let cstate = map
        .step_state
        .map(|(c, v)| col(c).map(|i| (i, v)))
        .transpose()?;
    let cstep = map.step_id.map(col).transpose()?;
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64, LogError> {
            let s = cells.get(i).copied().unwrap_or("").trim();
            s.parse::<f64>().map_err(|_| LogError::BadNumber {
                path: path.into(),
                line: n + 2,
                column: header.get(i).copied().unwrap_or("?").into(),
                found: s.into(),
            })
        };
        // Counters: a NaN or a fraction would become step 0 (`as i64`) and
        // merge every row into one step.
        let whole = |i: usize| -> Result<i64, LogError> {
            let x = num(i)?;
            if x.is_finite() && x.fract() == 0.0 && x.abs() < 9e15 {
                Ok(x as i64)
            } else {
                Err(LogError::NotWhole {
                    path: path.into(),
                    line: n + 2,
                    column: header.get(i).copied().unwrap_or("?").into(),
                    found: cells.get(i).copied().unwrap_or("").trim().into(),
                })
            }
        };
        let t_raw = num(ct)?;
        if !t_raw.is_finite() {
            return Err(LogError::BadNumber {
                path: path.into(),
                line: n + 2,
                column: map.time.into(),
                found: cells.get(ct).copied().unwrap_or("").trim().into(),
            });
        }
        let q = [num(cq[0])?, num(cq[1])?, num(cq[2])?, num(cq[3])?];
        let yaw = yaw_of(q);
        let in_step = match cstate {
            Some((i, v)) => cells.get(i).map(|s| s.trim()) == Some(v),
            None => true,
        };
        rows.push(Row {
            t_s: t_raw * map.time_unit_s,
            cmd: (num(cv)?, num(cw)?),
            wheels_radps: (num(cl)?, num(cr)?),
            yaw_rad: yaw,
            position_m: (num(cp[0])?, num(cp[1])?),
            pose_index: cpi.map(whole).transpose()?,
            step: if in_step {
                cstep.map(whole).transpose()?
            } else {
                None
            },
        });
    }
    Ok(rows)
}

/// Why a bag could not be used for calibration.
#[derive(Debug, thiserror::Error)]
pub enum BagLogError {
    /// The bag could not be read.
    #[error(transparent)]
    Bag(#[from] rollguard_bag::BagError),
    /// A message could not be decoded.
    #[error("`{path}`: topic `{topic}`: {source}")]
    Decode {
        /// Path.
        path: String,
        /// Topic.
        topic: String,
        /// Error.
        source: rollguard_bag::cdr::CdrError,
    },
    /// A topic calibration needs is absent.
    #[error(
        "`{path}`: no {what} on `{topic}` (topics in the bag: {present}); name it with {flag}"
    )]
    MissingTopic {
        /// Path.
        path: String,
        /// Topic.
        topic: String,
        /// What was expected there.
        what: &'static str,
        /// The flag that names it.
        flag: &'static str,
        /// The bag's topics, with their types.
        present: String,
    },
    /// A topic has a type calibration cannot use there.
    #[error("`{path}`: topic `{topic}` is {found}, expected the {expected}")]
    WrongType {
        /// Path.
        path: String,
        /// Topic.
        topic: String,
        /// The types it may have.
        expected: &'static str,
        /// Its type in the bag.
        found: String,
    },
}

/// Which topics of a bag calibration reads. Each type is taken from the
/// bag, so one set of names serves the simulator's bags and a robot's.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagTopics {
    /// The executed command: `geometry_msgs/msg/TwistStamped` or `Twist`.
    pub cmd: String,
    /// `sensor_msgs/msg/JointState` with the wheels' velocities, rad/s:
    /// the joints whose names contain `left` and `wheel` are averaged into
    /// the left side, `right` and `wheel` the right (the simulator's
    /// `left_wheel`, a Husky's `front_left_wheel_joint` and
    /// `rear_left_wheel_joint`).
    pub wheels: String,
    /// The turn-rate truth: `tf2_msgs/msg/TFMessage` (its first transform)
    /// or `nav_msgs/msg/Odometry` (its pose), a pose from motion capture,
    /// lidar or the simulator; or `sensor_msgs/msg/Imu`, whose gyro z (bias
    /// taken at rest) gives the turn rate only, with no speed truth.
    pub truth: String,
}

impl Default for BagTopics {
    /// What `rollguard sim --log` records.
    fn default() -> Self {
        Self {
            cmd: "/cmd_vel_out".into(),
            wheels: "/joint_states".into(),
            truth: "/tf".into(),
        }
    }
}

/// Where a bag's turn-rate truth came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Truth {
    /// A pose (TFMessage or Odometry): yaw and position.
    Pose,
    /// The IMU's gyro z, integrated into yaw after the bias is removed:
    /// turn rate only, no speed truth.
    Gyro {
        /// The bias removed, rad/s: the mean gyro z at rest.
        bias_radps: f64,
        /// The samples it was taken over (command zero and wheels still);
        /// 0: there was no rest, and no bias was removed.
        rest_samples: usize,
    },
}

/// A bag as calibration reads it.
#[derive(Clone, Debug)]
pub struct BagLog {
    /// One row per truth sample once a command and wheel speeds are known.
    pub rows: Vec<Row>,
    /// Where the truth came from.
    pub truth: Truth,
}

/// Wheel speeds below this, rad/s, count as still for the gyro bias (the
/// DRIVE Husky's wheels read ±0.02 rad/s at rest).
pub const REST_WHEEL_RADPS: f64 = 0.05;

/// The fewest rest samples the gyro bias is taken from (1 s at 50 Hz);
/// with fewer, no bias is removed and [`Truth::Gyro`] says so.
pub const MIN_REST_SAMPLES: usize = 50;

/// Reads a ROS 2 MCAP bag as `rollguard sim --log` writes it (the default
/// [`BagTopics`]). One row per pose; a step is a run of the same command.
pub fn read_bag(path: &std::path::Path) -> Result<Vec<Row>, BagLogError> {
    read_bag_topics(path, &BagTopics::default()).map(|b| b.rows)
}

enum TruthMsg {
    Pose(f64, f64, f64),
    Gyro(f64),
}

/// One truth sample: log time, s, the command and wheel speeds then, and
/// the truth.
type Sample = (f64, (f64, f64), (f64, f64), TruthMsg);

/// Reads a ROS 2 MCAP bag's command, wheel speeds and truth from `topics`
/// (types from the bag). One row per truth sample; a step is a run of the
/// same command.
pub fn read_bag_topics(path: &std::path::Path, topics: &BagTopics) -> Result<BagLog, BagLogError> {
    use rollguard_bag::msgs::{
        decode_imu, decode_joint_state, decode_odometry, decode_tf, decode_twist,
        decode_twist_stamped,
    };
    let p = path.display().to_string();
    let (msgs, bag_topics) = rollguard_bag::read_bag_with_topics(path)?;
    let present = || {
        let list: Vec<String> = bag_topics
            .iter()
            .map(|t| format!("{} [{}]", t.topic, t.type_name))
            .collect();
        if list.is_empty() {
            "none".to_string()
        } else {
            list.join(", ")
        }
    };
    let type_of = |topic: &str| {
        bag_topics
            .iter()
            .find(|t| t.topic == topic)
            .map(|t| t.type_name.clone())
    };
    let missing = |topic: &str, what: &'static str, flag: &'static str| BagLogError::MissingTopic {
        path: p.clone(),
        topic: topic.to_string(),
        what,
        flag,
        present: present(),
    };
    let wrong = |topic: &str, expected: &'static str, found: String| BagLogError::WrongType {
        path: p.clone(),
        topic: topic.to_string(),
        expected,
        found,
    };
    const CMD: &str = "executed command (geometry_msgs/msg/TwistStamped or Twist)";
    const WHEELS: &str = "wheel speeds (sensor_msgs/msg/JointState)";
    const TRUTH: &str =
        "turn-rate truth (tf2_msgs/msg/TFMessage, nav_msgs/msg/Odometry or sensor_msgs/msg/Imu)";
    let cmd_type = type_of(&topics.cmd).ok_or_else(|| missing(&topics.cmd, CMD, "--cmd-topic"))?;
    let cmd_stamped = match cmd_type.as_str() {
        "geometry_msgs/msg/TwistStamped" => true,
        "geometry_msgs/msg/Twist" => false,
        _ => return Err(wrong(&topics.cmd, CMD, cmd_type)),
    };
    let wheels_type =
        type_of(&topics.wheels).ok_or_else(|| missing(&topics.wheels, WHEELS, "--wheels-topic"))?;
    if wheels_type != "sensor_msgs/msg/JointState" {
        return Err(wrong(&topics.wheels, WHEELS, wheels_type));
    }
    let truth_type =
        type_of(&topics.truth).ok_or_else(|| missing(&topics.truth, TRUTH, "--truth-topic"))?;
    let gyro = match truth_type.as_str() {
        "tf2_msgs/msg/TFMessage" | "nav_msgs/msg/Odometry" => false,
        "sensor_msgs/msg/Imu" => true,
        _ => return Err(wrong(&topics.truth, TRUTH, truth_type)),
    };
    let decode_err = |topic: &str, source| BagLogError::Decode {
        path: p.clone(),
        topic: topic.into(),
        source,
    };
    let (mut cmd, mut wheels) = (None::<(f64, f64)>, None::<(f64, f64)>);
    let (mut seen_cmd, mut seen_wheels) = (false, false);
    // (log time s, command, wheels, truth) per truth sample.
    let mut samples: Vec<Sample> = Vec::new();
    for m in &msgs {
        let t_s = m.log_time_ns as f64 * 1e-9;
        if m.topic == topics.cmd {
            let (v, w) = if cmd_stamped {
                decode_twist_stamped(&m.data).map(|(_, _, v, w)| (v, w))
            } else {
                decode_twist(&m.data)
            }
            .map_err(|e| decode_err(&m.topic, e))?;
            cmd = Some((v, w));
            seen_cmd = true;
        } else if m.topic == topics.wheels {
            let (names, vel) = decode_joint_state(&m.data).map_err(|e| decode_err(&m.topic, e))?;
            if let (Some(l), Some(r)) = (
                side_speed(&names, &vel, "left"),
                side_speed(&names, &vel, "right"),
            ) {
                wheels = Some((l, r));
                seen_wheels = true;
            }
        } else if m.topic == topics.truth {
            let truth = if gyro {
                let imu = decode_imu(&m.data).map_err(|e| decode_err(&m.topic, e))?;
                TruthMsg::Gyro(imu.angular_velocity_radps[2])
            } else if truth_type == "nav_msgs/msg/Odometry" {
                let o = decode_odometry(&m.data).map_err(|e| decode_err(&m.topic, e))?;
                TruthMsg::Pose(yaw_of(o.orientation), o.position_m[0], o.position_m[1])
            } else {
                let Some((_, _, _, pos, q)) =
                    decode_tf(&m.data).map_err(|e| decode_err(&m.topic, e))?
                else {
                    continue;
                };
                TruthMsg::Pose(yaw_of(q), pos[0], pos[1])
            };
            if let (Some(c), Some(wh)) = (cmd, wheels) {
                samples.push((t_s, c, wh, truth));
            }
        }
    }
    if !seen_cmd {
        return Err(missing(&topics.cmd, CMD, "--cmd-topic"));
    }
    if !seen_wheels {
        return Err(missing(
            &topics.wheels,
            "wheel speeds (JointState velocities of joints named *left*wheel* and *right*wheel*)",
            "--wheels-topic",
        ));
    }
    if samples.is_empty() {
        return Err(missing(&topics.truth, TRUTH, "--truth-topic"));
    }
    let truth = if gyro {
        let rest: Vec<f64> = samples
            .iter()
            .filter(|(_, c, wh, _)| {
                *c == (0.0, 0.0) && wh.0.abs() < REST_WHEEL_RADPS && wh.1.abs() < REST_WHEEL_RADPS
            })
            .filter_map(|(.., t)| match t {
                TruthMsg::Gyro(g) if g.is_finite() => Some(*g),
                _ => None,
            })
            .collect();
        let (bias_radps, rest_samples) = if rest.len() >= MIN_REST_SAMPLES {
            (rest.iter().sum::<f64>() / rest.len() as f64, rest.len())
        } else {
            (0.0, 0)
        };
        Truth::Gyro {
            bias_radps,
            rest_samples,
        }
    } else {
        Truth::Pose
    };
    let bias = match truth {
        Truth::Gyro { bias_radps, .. } => bias_radps,
        Truth::Pose => 0.0,
    };
    let (mut rows, mut step, mut last_cmd, mut yaw, mut last_t) =
        (Vec::new(), 0i64, None::<(f64, f64)>, 0.0f64, None::<f64>);
    for (k, (t_s, c, wh, tm)) in samples.into_iter().enumerate() {
        if last_cmd != Some(c) {
            step += 1;
            last_cmd = Some(c);
        }
        let (yaw_rad, position_m) = match tm {
            TruthMsg::Pose(y, x, py) => (y, (x, py)),
            TruthMsg::Gyro(g) => {
                // The rate over the interval before this sample (a gap of
                // more than 1 s is not integrated across).
                if let Some(t0) = last_t {
                    let dt = t_s - t0;
                    if dt > 0.0 && dt <= 1.0 && g.is_finite() {
                        yaw += (g - bias) * dt;
                    }
                }
                (yaw, (f64::NAN, f64::NAN))
            }
        };
        last_t = Some(t_s);
        rows.push(Row {
            t_s,
            cmd: c,
            wheels_radps: wh,
            yaw_rad,
            position_m,
            pose_index: Some(k as i64 + 1),
            step: Some(step),
        });
    }
    Ok(BagLog { rows, truth })
}

/// The mean velocity of the joints whose lower-case names contain `side`
/// and `wheel`; None when there is none (or a velocity is missing).
fn side_speed(names: &[String], vel: &[f64], side: &str) -> Option<f64> {
    let mut sum = 0.0;
    let mut n = 0usize;
    for (i, name) in names.iter().enumerate() {
        let lower = name.to_ascii_lowercase();
        if lower.contains(side) && lower.contains("wheel") {
            sum += *vel.get(i)?;
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Yaw of a quaternion (x, y, z, w), rad.
fn yaw_of(q: [f64; 4]) -> f64 {
    (2.0 * (q[3] * q[2] + q[0] * q[1])).atan2(1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]))
}

/// The log's runs of consecutive rows that share one step number, in order,
/// as (step number, rows); rows without a step are skipped.
pub fn step_runs(rows: &[Row]) -> Vec<(i64, &[Row])> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let Some(id) = rows[i].step else {
            i += 1;
            continue;
        };
        let start = i;
        while i < rows.len() && rows[i].step == Some(id) {
            i += 1;
        }
        out.push((id, &rows[start..i]));
    }
    out
}

/// The rows that carry a new ground-truth pose (the pose counter changed,
/// or the log has none): the lidar's ICP poses arrive at about 10 Hz and
/// are held between them in a 20 Hz log.
pub fn fresh_poses<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Vec<&'a Row> {
    let mut fresh: Vec<&Row> = Vec::new();
    for r in rows {
        if fresh
            .last()
            .is_none_or(|l| r.pose_index.is_none() || r.pose_index != l.pose_index)
        {
            fresh.push(r);
        }
    }
    fresh
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const HEADER: &str = "t_ns,calib_state,calib_step,icp_index,cmd_vel_x,cmd_vel_omega,meas_left_vel,meas_right_vel,icp_pos_x,icp_pos_y,icp_quat_x,icp_quat_y,icp_quat_z,icp_quat_w";

    fn csv(step: &str, index: &str) -> String {
        let mut text = format!("{HEADER}\n");
        for k in 0..3 {
            text.push_str(&format!(
                "{},calib,{step},{index},0.5,0.2,1,1.2,0,0,0,0,0,1\n",
                k * 50_000_000
            ));
        }
        text
    }

    #[test]
    fn a_step_number_or_pose_index_that_is_not_a_whole_number_is_an_error_not_step_0() {
        for (step, index, column) in [
            ("NaN", "1", "calib_step"),
            ("inf", "1", "calib_step"),
            ("2.5", "1", "calib_step"),
            ("1", "nan", "icp_index"),
        ] {
            let e = read_csv("log.csv", &csv(step, index), &ColumnMap::DRIVE)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("log.csv")
                    && e.contains("line 2")
                    && e.contains(column)
                    && e.contains("whole number"),
                "{e}"
            );
        }
        let rows = read_csv("log.csv", &csv("3", "7"), &ColumnMap::DRIVE).unwrap();
        assert_eq!((rows[0].step, rows[0].pose_index), (Some(3), Some(7)));
        let e = read_csv(
            "log.csv",
            &csv("1", "1").replacen("\n0,", "\nnan,", 1),
            &ColumnMap::DRIVE,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("t_ns") && e.contains("nan"), "{e}");
    }
}
