//! Shared by the steered-stop regressions: a monitor on a shipped
//! platform file, and a measured state on a plane slope.

use rollguard_config::load_platform;
use rollguard_core::{Attitude, MeasuredState, Mode, Monitor, Platform, Settings, Twist};

/// The built-in platform `name` (a file under `platforms/`), as loaded.
pub fn shipped(name: &str) -> Platform {
    match load_platform(name) {
        Ok(loaded) => loaded.platform,
        Err(e) => panic!("the shipped platform {name} does not load: {e}"),
    }
}

/// A monitor on `platform` in `mode`, told the grip `terrain_friction`
/// (μ, dimensionless), every other setting at its default.
pub fn monitor(platform: Platform, mode: Mode, terrain_friction: f64) -> Monitor {
    match Monitor::new(
        platform,
        Settings {
            mode,
            terrain_friction,
            ..Settings::default()
        },
    ) {
        Ok(m) => m,
        Err(e) => panic!("settings mode {mode:?}, terrain_friction {terrain_friction}: {e}"),
    }
}

/// Measured `twist` on a `slope_deg` plane, the heading `heading_deg`
/// from the fall line, stamped `t_s`.
pub fn on(slope_deg: f64, heading_deg: f64, twist: Twist, t_s: f64) -> MeasuredState {
    MeasuredState {
        twist,
        attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
        stamp_s: t_s,
    }
}
