//! The node's ROS parameters: `enabled`, `mode` and `rho_max`, settable
//! with `ros2 param set` (ros2-client serves the parameter services), each
//! checked here before it is accepted, as the config file's values are.
//! No DDS in this file: [`check`] is what the node's parameter validator
//! calls, [`Requested`] what its loop reads back.
//!
//! When a change takes effect is the supervisor's business
//! ([`crate::supervisor::Supervisor::request_settings`]): `enabled` at once,
//! `mode` and `rho_max` once the command source is idle and the output zero,
//! so that a monitor is never rebuilt under a moving robot.

use rollguard_core::{Mode, Settings};

/// Parameter names, as `ros2 param get /rollguard NAME` takes them.
pub const ENABLED: &str = "enabled";
/// See [`ENABLED`].
pub const MODE: &str = "mode";
/// See [`ENABLED`].
pub const RHO_MAX: &str = "rho_max";

/// A parameter's value, as the node reads it (ros2-client's
/// `ParameterValue` without the types the node never declares).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// `double` (an integer given on the command line reads as one).
    Double(f64),
    /// `string`.
    Text(String),
    /// Any other type.
    Other(&'static str),
}

/// `brake`, `limit` or `paper`.
pub fn parse_mode(text: &str) -> Option<Mode> {
    [Mode::Brake, Mode::Limit, Mode::Paper]
        .into_iter()
        .find(|m| m.as_str() == text)
}

/// Whether `value` may be set for `name`, given the settings in force:
/// `Err` carries the reason `ros2 param set` prints.
pub fn check(name: &str, value: &Value, current: &Settings) -> Result<(), String> {
    match (name, value) {
        (ENABLED, Value::Bool(_)) => Ok(()),
        (MODE, Value::Text(t)) => parse_mode(t).map(|_| ()).ok_or_else(|| {
            format!("mode must be \"brake\", \"limit\" or \"paper\", found \"{t}\"")
        }),
        (RHO_MAX, Value::Double(r)) => {
            let mut s = *current;
            s.rho_max = *r;
            s.validate().map_err(|e| {
                format!(
                    "rho_max: expected {}, found {}",
                    e.expected,
                    rollguard_config::Num(e.found)
                )
            })
        }
        (ENABLED, v) => Err(format!("enabled must be a bool, found {}", kind(v))),
        (MODE, v) => Err(format!("mode must be a string, found {}", kind(v))),
        (RHO_MAX, v) => Err(format!("rho_max must be a double, found {}", kind(v))),
        // Parameters ros2-client declares itself (use_sim_time) are its own.
        _ => Ok(()),
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Bool(_) => "a bool",
        Value::Double(_) => "a double",
        Value::Text(_) => "a string",
        Value::Other(t) => t,
    }
}

/// What the parameters ask for, read back every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Requested {
    /// `enabled`.
    pub enabled: bool,
    /// `mode` and `rho_max` applied to the settings the node started with.
    pub settings: Settings,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn each_parameter_takes_only_its_type_and_its_range() {
        let s = Settings::default();
        assert!(check(ENABLED, &Value::Bool(false), &s).is_ok());
        assert!(check(MODE, &Value::Text("limit".into()), &s).is_ok());
        assert!(check(RHO_MAX, &Value::Double(0.7), &s).is_ok());
        let e = check(MODE, &Value::Text("gentle".into()), &s).unwrap_err();
        assert!(e.contains("gentle") && e.contains("brake"), "{e}");
        let e = check(RHO_MAX, &Value::Double(1.5), &s).unwrap_err();
        assert!(
            e.starts_with("rho_max: expected") && e.contains("1.5"),
            "{e}"
        );
        let e = check(RHO_MAX, &Value::Double(f64::NAN), &s).unwrap_err();
        assert!(e.contains("NaN"), "{e}");
        let e = check(ENABLED, &Value::Text("no".into()), &s).unwrap_err();
        assert_eq!(e, "enabled must be a bool, found a string");
        assert!(check("use_sim_time", &Value::Bool(true), &s).is_ok());
    }

    #[test]
    fn modes_parse_by_their_config_names() {
        assert_eq!(parse_mode("brake"), Some(Mode::Brake));
        assert_eq!(parse_mode("paper"), Some(Mode::Paper));
        assert_eq!(parse_mode("Brake"), None);
    }
}
