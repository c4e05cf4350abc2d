//! The simulated vehicle against the analytic numbers it must reproduce.

use rollguard_core::{presets, rollover::static_tip_angle_rad, Side};
use rollguard_sim::vehicle::{PhysicsSettings, World};

fn settings(slope_deg: f64, friction: f64) -> PhysicsSettings {
    PhysicsSettings {
        dt_s: 0.001,
        solver_iterations: 8,
        pgs_iterations: rollguard_sim::scenario::DEFAULT_PGS_ITERATIONS,
        friction,
        slope_rad: slope_deg.to_radians(),
        wheel_torque_max_nm: 60.0,
        motor_gain_nms_per_rad: 500.0,
        edge: None,
    }
}

/// Ramps the slope up by 1°/s with the wheels held; returns the slope at
/// which one side's wheels leave the ground.
fn tip_angle_deg(yaw_deg: f64) -> f64 {
    tip_angle_of(&presets::husky(), yaw_deg, 45.0)
}

/// The same for any platform, from `start_deg`.
fn tip_angle_of(p: &rollguard_core::Platform, yaw_deg: f64, start_deg: f64) -> f64 {
    rollguard_sim::simcheck::static_tip_angle_deg(
        p,
        settings(start_deg, 3.0),
        yaw_deg.to_radians(),
        start_deg,
    )
}

#[test]
fn static_tipping_matches_the_outer_edge_angle_on_both_sides() {
    let p = presets::husky();
    // Yaw +90°: downhill on the right, tipping toward the CG side.
    let right = tip_angle_deg(90.0);
    let want_right = static_tip_angle_rad(&p, Side::Right).to_degrees();
    let left = tip_angle_deg(-90.0);
    let want_left = static_tip_angle_rad(&p, Side::Left).to_degrees();
    println!(
        "tip right {right:.2} (analytic {want_right:.2}), left {left:.2} (analytic {want_left:.2})"
    );
    assert!(
        (right - want_right).abs() < 2.0,
        "right {right} vs {want_right}"
    );
    assert!((left - want_left).abs() < 2.0, "left {left} vs {want_left}");
}

#[test]
fn static_pitch_over_matches_the_axle_angle_at_both_ends() {
    // Jackal: atan((wheelbase/2)/h) = atan(0.131/0.1271) = 45.87°, facing
    // downhill (over the front axle) and uphill (over the rear).
    let p = presets::jackal();
    let want = static_tip_angle_rad(&p, Side::Front).to_degrees();
    let front = tip_angle_of(&p, 0.0, 35.0);
    let rear = tip_angle_of(&p, 180.0, 35.0);
    println!("pitch-over front {front:.2}, rear {rear:.2} (analytic {want:.2})");
    assert!((front - want).abs() < 2.0, "front {front} vs {want}");
    assert!((rear - want).abs() < 2.0, "rear {rear} vs {want}");
}

/// Regression: set down 2 mm above a 34.805° side slope (6° below its
/// 40.8° tip angle), the top-box Jackal with 8 contact sweeps rocked over
/// and rolled off before the ramp began, and `simcheck` reported its static
/// tip angle 6° low. The check now sets the vehicle down flat and tilts the
/// plane to the start.
#[test]
fn a_static_tip_angle_does_not_depend_on_where_the_ramp_starts() {
    let p = rollguard_config::load_platform("jackal-top-box")
        .unwrap()
        .platform;
    let want = static_tip_angle_rad(&p, Side::Right).to_degrees();
    let got = tip_angle_of(&p, 90.0, want - 6.0);
    println!(
        "top-box Jackal right: {got:.2} (analytic {want:.2}, ramp from {:.3})",
        want - 6.0
    );
    assert!((got - want).abs() < 1.5, "right {got} vs {want}");
}

use rollguard_core::Twist;
use rollguard_sim::controller::DiffDrive;

/// Drives with a constant command on flat ground; returns the mean speed
/// (along the path) and yaw rate over the last `measure_s` seconds.
fn drive_flat(cmd: Twist, friction: f64, run_s: f64, measure_s: f64) -> (f64, f64) {
    let p = presets::husky();
    let mut w = World::new(&p, settings(0.0, friction), 0.0);
    let mut drive = DiffDrive::new(&p, 0.001);
    let steps = (run_s / 0.001) as usize;
    let from = steps - (measure_s / 0.001) as usize;
    let (mut dist, mut yaw, mut last) = (0.0, 0.0, w.truth());
    for i in 0..steps {
        let (l, r) = drive.step(cmd);
        w.set_wheel_targets(l, r);
        w.step();
        let t = w.truth();
        if i >= from {
            dist +=
                (t.position_m[0] - last.position_m[0]).hypot(t.position_m[1] - last.position_m[1]);
            yaw += rollguard_sim::autonomy::wrap(t.yaw_rad - last.yaw_rad);
        }
        last = t;
    }
    (dist / measure_s, yaw / measure_s)
}

#[test]
fn straight_driving_reaches_the_commanded_speed_on_flat_ground() {
    let (v, w) = drive_flat(Twist::new(0.8, 0.0), 1.0, 4.0, 2.0);
    println!("straight: v {v:.3} m/s, w {w:.4} rad/s");
    assert!((v - 0.8).abs() < 0.03, "{v}");
    assert!(w.abs() < 0.02, "{w}");
}

#[test]
fn skid_turning_under_turns_like_the_real_husky() {
    // DESIGN.md §6: relative to the kinematic turn rate over the geometric
    // track, (u_R − u_L)/T, skid turning yields about 1/1.875 of it (which is
    // why Clearpath's controller multiplies the track by 1.875).
    let p = presets::husky();
    let half = 0.5 * p.geometry.track_m * p.kinematics.controller_track_multiplier;
    let kinematic = 2.0 * half / p.geometry.track_m; // for a 1 rad/s command
    let (_, w) = drive_flat(Twist::new(0.0, 1.0), 1.0, 6.0, 3.0);
    let ratio = w / kinematic;
    println!("in-place turn: {w:.3} rad/s of {kinematic:.3} kinematic, ratio {ratio:.3} (1/1.875 = 0.533)");
    assert!((ratio - 1.0 / 1.875).abs() < 0.1, "{ratio}");
}

/// Issue 9: the simulator is evidence only where its ride matches the real
/// robot's. At the field campaign's grips the simulated Husky's 20-ms IMU
/// statistics in straight runs and skid turns must fall inside what a real
/// Husky A200 feels on five terrains (f_z p5–p95 band ≤ 5 m/s², f_y sd ≤
/// 3.5 m/s²; the real maxima over classes with ≥ 5 s of data are 3.5 and
/// 3.3, shared/data/borealtc-asphalt/ride-statistics.csv). At the paper's
/// μ = 3 with its 200 N m wheels the skid turn judders far outside it —
/// why that campaign's counts carry a caveat.
#[test]
fn the_simulated_ride_matches_the_real_husky_at_real_grips_and_not_at_mu_3() {
    use rollguard_sim::ride::{ride_statistics, RideClass};
    use rollguard_sim::simcheck::drive_flat;
    let ride = |mu: f64, torque: f64, cmd: Twist, class: RideClass| {
        let ph = PhysicsSettings {
            wheel_torque_max_nm: torque,
            ..settings(0.0, mu)
        };
        let p = rollguard_config::load_platform("husky-gazebo")
            .unwrap()
            .platform;
        let s: Vec<_> = drive_flat(&p, ph, &[(0.0, cmd)], 6.0)
            .into_iter()
            .filter(|x| x.t_s > 1.5)
            .collect();
        let r = ride_statistics(&s);
        *r.iter()
            .find(|c| c.class == class)
            .unwrap_or_else(|| panic!("no {class:?} blocks: {r:?}"))
    };
    for mu in [0.5, 1.2] {
        for (cmd, class) in [
            (Twist::new(0.8, 0.0), RideClass::Straight),
            (Twist::new(0.0, 0.5), RideClass::TurnInPlace),
            (Twist::new(0.35, 0.35), RideClass::TurnMoving),
        ] {
            let c = ride(mu, 60.0, cmd, class);
            println!(
                "mu {mu}: {class:?} f_z band {:.2}, f_y sd {:.2}",
                c.fz.band(),
                c.fy.sd
            );
            assert!(
                c.fz.band() <= 5.0 && c.fy.sd <= 3.5,
                "mu {mu} {class:?}: {c:?}"
            );
        }
    }
    let judder = ride(3.0, 200.0, Twist::new(0.0, 0.5), RideClass::TurnInPlace);
    println!(
        "mu 3, 200 N m: turn in place f_z band {:.1}, f_y sd {:.1}",
        judder.fz.band(),
        judder.fy.sd
    );
    assert!(judder.fz.band() > 5.0 && judder.fy.sd > 3.5, "{judder:?}");
}

#[test]
fn a_cloned_world_steps_bit_identically_to_the_original() {
    // A Husky skid-turning on 40° at μ = 3 (contacts making and breaking,
    // the paper campaign's judder): clone it mid-turn, then step both with
    // the same changing wheel targets; every state must match to the bit.
    let mut world = World::new(&presets::husky(), settings(40.0, 3.0), 0.7);
    let targets = |k: usize| {
        let w = if (k / 700) % 2 == 0 { 1.0 } else { -0.6 };
        (2.0 - 4.0 * w, 2.0 + 4.0 * w)
    };
    for k in 0..1500 {
        let (l, r) = targets(k);
        world.set_wheel_targets(l, r);
        world.step();
    }
    let mut copy = world.clone();
    let bits = |t: &rollguard_sim::vehicle::Truth| {
        let mut v: Vec<u64> = t.position_m.iter().map(|x| x.to_bits()).collect();
        v.extend(t.orientation.iter().map(|x| x.to_bits()));
        v.extend(t.linvel_mps.iter().map(|x| x.to_bits()));
        v.extend(t.angvel_radps.iter().map(|x| x.to_bits()));
        v.push(t.wheels_in_contact as u64);
        v
    };
    let mut moved = 0.0f64;
    for k in 1500..4500 {
        let (l, r) = targets(k);
        world.set_wheel_targets(l, r);
        copy.set_wheel_targets(l, r);
        world.step();
        copy.step();
        let (a, b) = (world.truth(), copy.truth());
        assert_eq!(bits(&a), bits(&b), "step {k}: {a:?} vs {b:?}");
        assert_eq!(
            world.wheel_spin_radps(),
            copy.wheel_spin_radps(),
            "step {k}"
        );
        assert_eq!(world.time_s().to_bits(), copy.time_s().to_bits());
        moved = moved.max(a.position_m[0].hypot(a.position_m[1]));
    }
    // It did move (a test of two parked worlds would prove nothing).
    assert!(moved > 0.5, "moved only {moved} m");
}

/// A fold in the ground (`GroundEdge`) is where it is said to be and turns
/// the chassis by its angle: a Husky driven straight at 0.5 m/s over a
/// fold 2 m ahead (its bearing 0, along +x) pitches nose-down by the fold
/// over a crest and nose-up over a sag, with all four wheels on the ground
/// before and after.
#[test]
fn a_fold_in_the_ground_turns_the_chassis_by_its_angle_where_it_lies() {
    use rollguard_sim::vehicle::GroundEdge;
    let p = presets::husky();
    for fold_deg in [10.0f64, -10.0] {
        let ph = PhysicsSettings {
            edge: Some(GroundEdge {
                distance_m: 2.0,
                bearing_rad: 0.0,
                fold_rad: fold_deg.to_radians(),
            }),
            ..settings(0.0, 1.0)
        };
        let dt = ph.dt_s;
        let mut world = World::new(&p, ph, 0.0);
        let mut drive = DiffDrive::new(&p, dt);
        let mut before = None;
        let mut after = None;
        for _ in 0..((12.0 / dt).round() as usize) {
            let (l, r) = drive.step(Twist::new(0.5, 0.0));
            world.set_wheel_targets(l, r);
            world.step();
            let t = world.truth();
            let x = t.position_m[0];
            // Nose-down is a forward axis pointing below the base plane.
            let fwd_z = {
                let [qx, qy, qz, qw] = t.orientation;
                2.0 * (qx * qz - qw * qy)
            };
            if before.is_none() && x > 1.0 {
                before = Some((fwd_z, t.wheels_in_contact, t.position_m[2]));
            }
            if after.is_none() && x > 4.0 {
                after = Some((fwd_z, t.wheels_in_contact, t.position_m[2], x));
            }
        }
        let (fz0, n0, z0) = before.expect("reached 1 m");
        let (fz1, n1, z1, x1) = after.expect("reached 4 m");
        let pitch_down_deg = (-fz1).asin().to_degrees();
        println!(
            "fold {fold_deg}: before {fz0:.4} ({n0} wheels), after {pitch_down_deg:.2} deg \
             ({n1} wheels), z {z0:.3} -> {z1:.3} m at x {x1:.2} m"
        );
        assert!(fz0.abs() < 0.01, "level before the fold: {fz0}");
        assert_eq!((n0, n1), (4, 4));
        assert!(
            (pitch_down_deg - fold_deg).abs() < 1.0,
            "fold {fold_deg}: {pitch_down_deg}"
        );
        // Past the fold the ground is lower (crest) or higher (sag) by the
        // fold's slope times the distance past it (the chassis' height
        // over its ground, about the same, within 0.1 m).
        let expected = z0 - (x1 - 2.0) * fold_deg.to_radians().tan();
        assert!(
            (z1 - expected).abs() < 0.1,
            "fold {fold_deg}: z {z1} against {expected}"
        );
    }
}
