# One decision of the rollguard rollover monitor, published every tick on
# rollguard/state and recorded under this name in rollguard's bags.
# The rollover index is dimensionless: 0 on level ground at rest, 1 where
# one side's wheels (or one axle's, for a pitch-over) lift; the monitor's
# limit is rho_max (0.8 by default). NaN in a float64 means "not assessed".

# stamp: the time of the tick (system time from the node; simulation time in
# `rollguard sim` recordings; bag time in `rollguard replay` output).
# frame_id: empty from the node and replay, "base_link" from the simulator.
std_msgs/Header header

# Safety class of the measured state: "safeable", "critical", "unsafe", or
# "unknown" (no assessment: an input is missing, stale or invalid).
string safety_class

# What was done with the proposed command: "pass", "limit" or "brake".
string action

# Fraction of the proposed command that was kept, dimensionless in [0, 1]:
# 1 passed unchanged, 0 braked.
float64 limit_scale

# Peak predicted rollover index over the horizon if the proposed command
# were executed, dimensionless (NaN when safety_class is "unknown").
float64 peak_index

# Side that peak tips toward: "left", "right", "front" or "rear"
# (meaningless when safety_class is "unknown").
string peak_side

# Peak predicted rollover index over the horizon of the output command,
# dimensionless (NaN when safety_class is "unknown").
float64 output_peak_index

# Rollover index of the measured state now, dimensionless.
float64 index_now

# rho_max minus peak_index, dimensionless; negative when the proposed
# command would exceed the limit.
float64 margin

# Predicted time until the proposed command's index first reaches rho_max,
# seconds; NaN when it does not within the horizon.
float64 time_to_limit_s

# Machine-readable reason. "monitor_disabled" while the node's `enabled`
# parameter is false (commands pass unchanged). An input fault, when there
# is one: "no_command", "no_odometry", "no_imu", "stale_command",
# "stale_odometry", "stale_imu", "rejected_command", "inactive" (lifecycle
# state not active). Otherwise the monitor's own: "safeable",
# "command_recoverable", "command_unrecoverable", "command_limited",
# "unrecoverable", "cannot_stop_on_slope", "drive_under_cg" (braking
# would pitch the vehicle over its leading axle: the speed rises toward
# the command, no turn, to bring the wheels under the centre of gravity),
# "risk_lowering" (unsafe, but the command's worst case is no worse than
# stopping and it ends at a lower index: passed), "steered_stop" (the
# command fails: braking, but keeping the command's turn or a part of it,
# which lowers the worst static index), "release_hold",
# "acceleration_limited", "non_finite_input", "out_of_range_input",
# "stale_state", "clock_went_backwards", "command_saturated",
# "command_refused", in paper mode "paper_safeable", "paper_critical",
# "paper_unsafe", "paper_hold", and from the campaigns' baseline policies
# (lateral-accel, tilt-stop, fasm) "baseline_pass", "baseline_limited",
# "baseline_stopped".
string reason_code

# The reason in words, for people.
string reason

# The proposed command as received: linear.x in m/s, angular.z in rad/s
# (REP-103, counter-clockwise positive); the other four components are 0.
geometry_msgs/Twist command_in

# The monitor's output command, in the same units: what cmd_vel_out carries
# on a tick the node publishes (with on_failure = "stop-publishing" it goes
# silent on a fault, and with on_idle = "silent" once an idle source's stop
# is done, while this still shows the decision).
geometry_msgs/Twist command_out
