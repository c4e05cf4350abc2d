//! The other direction: a validated [`Platform`] or [`Settings`] as the file
//! text the parsers read, every key written, so that a recording can carry
//! the exact monitor it was made with (`rollguard sim --log` puts both in
//! the bag's metadata; `rollguard replay` uses them). Reading back gives the
//! same values, bit for bit: floats are written in Rust's shortest
//! round-trip form.

use std::fmt::Write;

use rollguard_core::{IndexForm, ModelKind, Platform, Quadratic, Settings};

fn num(x: f64) -> String {
    // `{:?}` is the shortest text that reads back as the same f64, and
    // always has a `.` or an exponent (a TOML float, not an integer).
    format!("{x:?}")
}

fn arr(xs: &[f64]) -> String {
    let parts: Vec<String> = xs.iter().map(|&x| num(x)).collect();
    format!("[{}]", parts.join(", "))
}

fn quad(q: Quadratic) -> String {
    arr(&[q.c2, q.c1, q.c0])
}

pub(crate) fn quoted(text: &str) -> String {
    // Names and descriptions carry no control characters (validated); a
    // quote or backslash is escaped.
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// `p` as a whole platform file (every section; payloads already combined
/// into `[mass]`), named `name`.
pub fn platform_text(name: &str, description: &str, p: &Platform) -> String {
    let (g, m, l, k, d, e) = (
        &p.geometry,
        &p.mass,
        &p.limits,
        &p.kinematics,
        &p.drive,
        &p.error_bounds,
    );
    let mut s = String::new();
    let _ = writeln!(s, "name = {}", quoted(name));
    let _ = writeln!(s, "description = {}", quoted(description));
    let _ = writeln!(s, "\n[geometry]");
    for (key, v) in [
        ("track_m", g.track_m),
        ("wheelbase_m", g.wheelbase_m),
        ("wheel_radius_m", g.wheel_radius_m),
        ("wheel_width_m", g.wheel_width_m),
    ] {
        let _ = writeln!(s, "{key} = {}", num(v));
    }
    let _ = writeln!(s, "\n[mass]");
    for (key, v) in [
        ("chassis_mass_kg", m.chassis_mass_kg),
        ("wheel_mass_kg", m.wheel_mass_kg),
        ("cg_height_m", m.cg_height_m),
        ("cg_lateral_offset_m", m.cg_lateral_offset_m),
        ("cg_longitudinal_offset_m", m.cg_longitudinal_offset_m),
        ("yaw_inertia_kgm2", m.yaw_inertia_kgm2),
        ("wheel_spin_inertia_kgm2", m.wheel_spin_inertia_kgm2),
        ("mass_uncertainty_kg", m.mass_uncertainty_kg),
    ] {
        let _ = writeln!(s, "{key} = {}", num(v));
    }
    let _ = writeln!(s, "wheels_per_side = {}", m.wheels_per_side);
    let _ = writeln!(s, "chassis_inertia_kgm2 = {}", arr(&m.chassis_inertia_kgm2));
    let _ = writeln!(s, "cg_uncertainty_m = {}", arr(&m.cg_uncertainty_m));
    let _ = writeln!(s, "\n[limits]");
    for (key, v) in [
        ("v_max_mps", l.v_max_mps),
        ("w_max_radps", l.w_max_radps),
        ("accel_max_mps2", l.accel_max_mps2),
        ("yaw_accel_max_radps2", l.yaw_accel_max_radps2),
        ("wheel_speed_max_mps", l.wheel_speed_max_mps),
        ("brake_decel_mps2", l.brake_decel_mps2),
        ("yaw_brake_decel_radps2", l.yaw_brake_decel_radps2),
    ] {
        let _ = writeln!(s, "{key} = {}", num(v));
    }
    let _ = writeln!(s, "\n[kinematics]");
    let _ = writeln!(s, "beta_m = {}", num(k.beta_m));
    let _ = writeln!(
        s,
        "controller_track_multiplier = {}",
        num(k.controller_track_multiplier)
    );
    let _ = writeln!(s, "\n[drive]");
    for (key, v) in [
        ("supply_voltage_v", d.supply_voltage_v),
        ("gear_ratio", d.gear_ratio),
        ("motor_constant_nm_per_a", d.motor_constant_nm_per_a),
        ("armature_resistance_ohm", d.armature_resistance_ohm),
        ("armature_inductance_h", d.armature_inductance_h),
        ("wheel_damping_nms_per_rad", d.wheel_damping_nms_per_rad),
        ("traction_stiffness_ns_per_m", d.traction_stiffness_ns_per_m),
        (
            "translational_damping_ns_per_m",
            d.translational_damping_ns_per_m,
        ),
        ("yaw_damping_nms_per_rad", d.yaw_damping_nms_per_rad),
    ] {
        let _ = writeln!(s, "{key} = {}", num(v));
    }
    let _ = writeln!(s, "\n[error_bounds]");
    let _ = writeln!(s, "turn_rate_vs_w = {}", quad(e.turn_rate_vs_w));
    let _ = writeln!(s, "turn_rate_vs_v = {}", quad(e.turn_rate_vs_v));
    let _ = writeln!(s, "speed_vs_v = {}", quad(e.speed_vs_v));
    let _ = writeln!(s, "speed_vs_w = {}", quad(e.speed_vs_w));
    s
}

/// `s` as a `[monitor]` table, every key written.
pub fn settings_text(s: &Settings) -> String {
    let mut t = String::from("[monitor]\n");
    let _ = writeln!(t, "mode = \"{}\"", s.mode.as_str());
    for (key, v) in [
        ("period_s", s.period_s),
        ("latency_s", s.latency_s),
        ("rho_max", s.rho_max),
        ("prediction_step_s", s.prediction_step_s),
        ("terrain_friction", s.terrain_friction),
        ("release_hold_s", s.release_hold_s),
        ("limit_stop_hold_s", s.limit_stop_hold_s),
        ("limit_release_per_s", s.limit_release_per_s),
        ("max_state_age_s", s.max_state_age_s),
        ("load_observer_tau_s", s.load_observer_tau_s),
    ] {
        let _ = writeln!(t, "{key} = {}", num(v));
    }
    let _ = writeln!(t, "limit_search_steps = {}", s.limit_search_steps);
    let _ = writeln!(
        t,
        "index_form = \"{}\"",
        match s.index_form {
            IndexForm::PerSide => "per-side",
            IndexForm::PaperEq7 => "paper-eq7",
        }
    );
    let _ = writeln!(
        t,
        "model = \"{}\"",
        match s.model {
            ModelKind::LinearGraph => "linear-graph",
            ModelKind::RateLimited => "rate-limited",
        }
    );
    t
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_platform_reads_back_as_itself() {
        for (name, _) in crate::BUILTIN_PLATFORMS {
            let p = crate::load_platform(name).unwrap();
            let text = platform_text(&p.name, "round trip \"quoted\"", &p.platform);
            let back = crate::parse_platform("t", &text).unwrap();
            assert_eq!(back.platform, p.platform, "{name}:\n{text}");
            assert_eq!(back.name, p.name);
        }
    }

    #[test]
    fn settings_read_back_as_themselves_in_every_mode() {
        for mut s in [Settings::default(), Settings::paper()] {
            s.rho_max = 0.1 + 0.2; // not a short decimal
            let text = settings_text(&s);
            assert_eq!(crate::parse_settings("t", &text).unwrap(), s, "{text}");
        }
        let s = Settings {
            mode: rollguard_core::Mode::Limit,
            model: ModelKind::RateLimited,
            ..Settings::default()
        };
        assert_eq!(crate::parse_settings("t", &settings_text(&s)).unwrap(), s);
    }
}
