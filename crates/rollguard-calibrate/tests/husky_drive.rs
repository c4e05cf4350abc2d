//! Calibration on the real Husky logs in `../shared/data/husky-drive/`
//! (read from there, never copied here). Skips, saying so, where absent.

use std::path::PathBuf;

use rollguard_calibrate::log::{read_csv, ColumnMap};
use rollguard_calibrate::pipeline::{calibrate, Options};

fn data(name: &str) -> Option<String> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/husky-drive")
        .join(name);
    match std::fs::read_to_string(&p) {
        Ok(t) => Some(t),
        Err(_) => {
            eprintln!(
                "SKIPPED: {} not found (the shared Husky data is absent on this machine)",
                p.display()
            );
            None
        }
    }
}

#[test]
fn wet_grass_log_gives_a_plausible_beta_and_a_covering_envelope() {
    let Some(text) = data("wetgrass.csv") else {
        return;
    };
    let rows = read_csv("wetgrass.csv", &text, &ColumnMap::DRIVE).unwrap();
    assert_eq!(rows.len(), 12_920);
    let c = calibrate(
        &rows,
        &rollguard_core::presets::husky(),
        &Options::default(),
    )
    .unwrap();
    println!(
        "beta in place {:?}, all {:?}; kinematic RMS {:.4}, model RMS {:.4}, coverage {:.3}",
        c.beta_in_place, c.beta_all, c.kinematic.rms_radps, c.model.rms_radps, c.heldout_coverage
    );
    // SOURCES.md: beta ≈ 1.05 m on the in-place steps (about 1.95 × the 0.538 m baseline).
    let (b_all, _, r2) = c.beta_all.unwrap();
    assert!((0.95..1.15).contains(&b_all), "{b_all}");
    assert!(r2 > 0.95, "{r2}");
    assert!(c.step_count >= 40);
    // Eq. 1 on the measured wheel speeds explains the turn rate far better
    // than the command does (the Husky under-turns and saturates).
    assert!(c.kinematic.rms_radps < 0.1 && c.command.rms_radps > 3.0 * c.kinematic.rms_radps);
    assert!(c.heldout_coverage > 0.95, "{}", c.heldout_coverage);
    // The ICP positions glitch on a few steps (measured speeds of 2-3 m/s
    // off the command): the speed envelope is fitted but not trusted.
    assert!(!c.speed_envelope_used);
    assert!(c.speed_model.rms_mps < 0.3, "{}", c.speed_model.rms_mps);
}

#[test]
fn a_missing_column_or_a_bad_cell_is_named() {
    let e = read_csv("x.csv", "t_ns,cmd_vel_x\n1,2\n", &ColumnMap::DRIVE)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cmd_vel_omega"), "{e}");
    let header = "t_ns,cmd_vel_x,cmd_vel_omega,meas_left_vel,meas_right_vel,icp_quat_x,icp_quat_y,icp_quat_z,icp_quat_w,icp_pos_x,icp_pos_y,icp_index,calib_state,calib_step";
    let text = format!("{header}\n1,a,0,0,0,0,0,0,1,0,0,0,calib,1\n");
    let e = read_csv("x.csv", &text, &ColumnMap::DRIVE)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 2") && e.contains("cmd_vel_x") && e.contains("`a`"),
        "{e}"
    );
}
