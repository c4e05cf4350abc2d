//! The rapier3d world: a flat ground, gravity tilted by the slope, and a
//! skid-steer vehicle built from a [`Platform`] (DESIGN.md §6).
//!
//! Frames: the world z axis is the slope normal; the fall line points along
//! world +x (gravity = g·(sin α, 0, −cos α)). So a vehicle with yaw ψ about
//! world z has heading ψ relative to the fall line, as
//! [`rollguard_core::Attitude`] defines it.
//!
//! The vehicle: one chassis body with the platform's chassis mass, CG and
//! principal inertias set explicitly (its box collider has no density); one
//! body per wheel with a capsule collider along the axle (radius = wheel
//! radius, segment = tyre width, so tipping happens about the outer tyre
//! edge), joined to the chassis by an impulse revolute joint with a
//! force-based velocity motor and a torque limit. Coulomb friction, no
//! sleeping. The prototype's findings decided each of these (multibody
//! joints under-turn, the default friction model distorts skid turning,
//! sharp cylinders blow up, convex hulls flip, rounded cylinders jitter).

use rapier3d::prelude::*;
use rollguard_core::math::G_MPS2;
use rollguard_core::Platform;

/// Physics settings of one world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsSettings {
    /// Time step, s.
    pub dt_s: f64,
    /// Solver iterations per step.
    pub solver_iterations: usize,
    /// Projected-Gauss-Seidel sweeps inside each solver iteration (rapier's
    /// `num_internal_pgs_iterations`, its default 1; the scenarios' default
    /// is [`crate::scenario::DEFAULT_PGS_ITERATIONS`]). More sweeps converge
    /// the stick-slip contacts of a skid turn: with 1, a tall payload's
    /// high-grip turns throw the wheels off the ground far more than the
    /// same model does with 8 or 16 (README "Simulator settings").
    pub pgs_iterations: usize,
    /// Coulomb friction coefficient of ground and wheels.
    pub friction: f64,
    /// Slope inclination, rad.
    pub slope_rad: f64,
    /// Torque limit of each wheel's motor, N·m.
    pub wheel_torque_max_nm: f64,
    /// Velocity-motor gain, N·m per rad/s of speed error.
    pub motor_gain_nms_per_rad: f64,
    /// A fold in the ground, or None for one plane.
    pub edge: Option<GroundEdge>,
}

/// A straight fold in the ground: on its far side (away from the start at
/// the origin) the ground is turned about the fold line by `fold_rad`, so a
/// vehicle driving over it meets a crest (the far side drops away) or a
/// sag (it rises): the change of slope the monitor cannot see coming,
/// which a single tilted plane never shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundEdge {
    /// Distance from the start to the fold line, m (> 0).
    pub distance_m: f64,
    /// Direction from the start to the nearest point of the line, from the
    /// fall line (world +x) toward world +y, rad.
    pub bearing_rad: f64,
    /// Turn of the far side about the line, rad: > 0 it drops away (a
    /// crest), < 0 it rises (a sag).
    pub fold_rad: f64,
}

impl GroundEdge {
    /// True when the point (world x, y, m) is on the far side of the line.
    pub fn is_beyond(&self, xy_m: [f64; 2]) -> bool {
        let (s, c) = self.bearing_rad.sin_cos();
        xy_m[0] * c + xy_m[1] * s > self.distance_m
    }
}

/// Over which tip line a tilted chassis leans: a side (a roll-over, what
/// the monitor's index covers) or an end (a pitch-over, which it does not).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RollDirection {
    /// Over the left wheels.
    Left,
    /// Over the right wheels.
    Right,
    /// Over the front axle (nose down).
    Forward,
    /// Over the rear axle (nose up).
    Backward,
}

impl RollDirection {
    /// From the slope-normal components of the chassis forward (x) and left
    /// (y) axes: the axis further out of the plane says roll or pitch.
    pub fn of_lean(forward_up: f64, left_up: f64) -> Self {
        if forward_up.abs() > left_up.abs() {
            if forward_up > 0.0 {
                Self::Backward
            } else {
                Self::Forward
            }
        } else if left_up > 0.0 {
            Self::Right
        } else {
            Self::Left
        }
    }

    /// Lower-case name, as in the CSV.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
            Self::Forward => "forward",
            Self::Backward => "backward",
        }
    }

    /// Over an end rather than a side.
    pub fn is_pitch(self) -> bool {
        matches!(self, Self::Forward | Self::Backward)
    }
}

/// What the physics engine knows (ground truth; the monitor never sees it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// Chassis origin (geometric centre at axle height), world, m.
    pub position_m: [f64; 3],
    /// Yaw of the chassis x axis about the slope normal, rad (= heading from the fall line).
    pub yaw_rad: f64,
    /// Angle between the chassis up axis and the slope normal, rad.
    pub tilt_rad: f64,
    /// Which way the chassis is tilted: the tip line it leans over.
    pub lean: RollDirection,
    /// Chassis orientation (x, y, z, w), world.
    pub orientation: [f64; 4],
    /// Chassis linear velocity, world, m/s.
    pub linvel_mps: [f64; 3],
    /// Chassis angular velocity, world, rad/s.
    pub angvel_radps: [f64; 3],
    /// Number of wheels touching the ground.
    pub wheels_in_contact: usize,
}

#[derive(Clone, Copy)]
struct Wheel {
    collider: ColliderHandle,
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    left: bool,
}

/// The world with one vehicle in it.
pub struct World {
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    ground: ColliderHandle,
    /// The far side of a fold in the ground, if there is one.
    far_ground: Option<ColliderHandle>,
    wheels: Vec<Wheel>,
    settings: PhysicsSettings,
    time_s: f64,
}

impl Clone for World {
    /// The whole simulated state: bodies, colliders, joints (with their
    /// motor targets and warm-start impulses), the narrow phase's contact
    /// manifolds, the broad phase, islands and the CCD solver, copied;
    /// rapier's two pipelines hold only per-step workspace (its own docs:
    /// "not part of a snapshot") and are not `Clone`, so the copy gets fresh
    /// ones. `a_cloned_world_steps_bit_identically_to_the_original`
    /// (tests/physics.rs) checks that the copy then steps exactly as the
    /// original does.
    fn clone(&self) -> Self {
        let w = &self.world;
        Self {
            world: PhysicsWorld {
                gravity: w.gravity,
                integration_parameters: w.integration_parameters,
                physics_pipeline: rapier3d::pipeline::PhysicsPipeline::new(),
                collision_pipeline: rapier3d::pipeline::CollisionPipeline::new(),
                islands: w.islands.clone(),
                broad_phase: w.broad_phase.clone(),
                narrow_phase: w.narrow_phase.clone(),
                bodies: w.bodies.clone(),
                colliders: w.colliders.clone(),
                impulse_joints: w.impulse_joints.clone(),
                multibody_joints: w.multibody_joints.clone(),
                soft_bodies: w.soft_bodies.clone(),
                ccd_solver: w.ccd_solver.clone(),
            },
            chassis: self.chassis,
            ground: self.ground,
            far_ground: self.far_ground,
            wheels: self.wheels.clone(),
            settings: self.settings,
            time_s: self.time_s,
        }
    }
}

fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

impl World {
    /// Builds the world with the vehicle at rest (wheels just touching the
    /// ground) at the origin with the given yaw.
    pub fn new(platform: &Platform, settings: PhysicsSettings, yaw_rad: f64) -> Self {
        let mut world = PhysicsWorld::new();
        let (sa, ca) = (settings.slope_rad.sin(), settings.slope_rad.cos());
        world.gravity = v3(G_MPS2 * sa, 0.0, -G_MPS2 * ca);
        let ip = &mut world.integration_parameters;
        ip.dt = settings.dt_s as f32;
        ip.num_solver_iterations = settings.solver_iterations.max(1);
        ip.num_internal_pgs_iterations = settings.pgs_iterations.max(1);
        ip.friction_model = FrictionModel::Coulomb;

        let mu = settings.friction as f32;
        let (ground, far_ground) = match settings.edge {
            None => {
                let ground = ColliderBuilder::cuboid(1000.0, 1000.0, 0.5)
                    .translation(v3(0.0, 0.0, -0.5))
                    .friction(mu)
                    .build();
                (world.insert_collider(ground, None), None)
            }
            Some(e) => {
                // In the fold's frame (x toward the line, z the base
                // normal): the near slab ends at x = d, the far one starts
                // there, turned about the line's y axis (a positive turn
                // about y takes +x downward).
                let to_world = Rotation::from_rotation_z(e.bearing_rad as f32);
                let fold = Rotation::from_rotation_y(e.fold_rad as f32);
                let (half_x, half_y) = (400.0f32, 800.0f32);
                let d = e.distance_m as f32;
                let near = ColliderBuilder::cuboid(half_x, half_y, 0.5)
                    .translation(to_world * Vector::new(d - half_x, 0.0, -0.5))
                    .rotation(to_world.to_scaled_axis())
                    .friction(mu)
                    .build();
                let far_rot = to_world * fold;
                let far = ColliderBuilder::cuboid(half_x, half_y, 0.5)
                    .translation(
                        to_world
                            * (Vector::new(d, 0.0, 0.0) + fold * Vector::new(half_x, 0.0, -0.5)),
                    )
                    .rotation(far_rot.to_scaled_axis())
                    .friction(mu)
                    .build();
                (
                    world.insert_collider(near, None),
                    Some(world.insert_collider(far, None)),
                )
            }
        };

        let g = &platform.geometry;
        let m = &platform.mass;
        let r = g.wheel_radius_m;
        let total = m.total_mass_kg();
        let n_wheels = 2.0 * f64::from(m.wheels_per_side);
        // Chassis CG from the combined CG: the wheels sit at axle height,
        // symmetric about the centre line.
        let cg_z = (total * m.cg_height_m - n_wheels * m.wheel_mass_kg * r) / m.chassis_mass_kg;
        let cg_y = total * m.cg_lateral_offset_m / m.chassis_mass_kg;
        let cg_x = total * m.cg_longitudinal_offset_m / m.chassis_mass_kg;
        let origin_z = r + 0.002;
        let rot = Rotation::from_rotation_z(yaw_rad as f32);
        let chassis_mprops = MassProperties::new(
            v3(cg_x, cg_y, cg_z - r),
            m.chassis_mass_kg as f32,
            v3(
                m.chassis_inertia_kgm2[0],
                m.chassis_inertia_kgm2[1],
                m.chassis_inertia_kgm2[2],
            ),
        );
        let chassis_body = RigidBodyBuilder::dynamic()
            .translation(v3(0.0, 0.0, origin_z))
            .rotation(rot.to_scaled_axis())
            .additional_mass_properties(chassis_mprops)
            .can_sleep(false)
            .build();
        let half_x = 0.5 * g.wheelbase_m + 0.8 * r;
        let half_y = (0.5 * (g.track_m - g.wheel_width_m) - 0.01).max(0.05);
        let half_z = (0.8 * r).min(0.12);
        let chassis_box = ColliderBuilder::cuboid(half_x as f32, half_y as f32, half_z as f32)
            .translation(v3(0.0, 0.0, 0.02))
            .density(0.0)
            .friction(mu)
            .build();
        let (chassis, _) = world.insert(chassis_body, chassis_box);

        let per_side = usize::from(m.wheels_per_side);
        let i_other = m.wheel_mass_kg * (3.0 * r * r + g.wheel_width_m * g.wheel_width_m) / 12.0;
        let mut wheels = Vec::with_capacity(2 * per_side);
        for left in [true, false] {
            for k in 0..per_side {
                let x = if per_side == 1 {
                    0.0
                } else {
                    g.wheelbase_m * (k as f64 / (per_side - 1) as f64 - 0.5)
                };
                let y = if left {
                    0.5 * g.track_m
                } else {
                    -0.5 * g.track_m
                };
                let local = v3(x, y, 0.0);
                let world_pos = v3(0.0, 0.0, origin_z) + rot * local;
                let body = RigidBodyBuilder::dynamic()
                    .translation(world_pos)
                    .rotation(rot.to_scaled_axis())
                    .additional_mass_properties(MassProperties::new(
                        Vector::ZERO,
                        m.wheel_mass_kg.max(1e-3) as f32,
                        v3(
                            i_other.max(1e-5),
                            m.wheel_spin_inertia_kgm2,
                            i_other.max(1e-5),
                        ),
                    ))
                    .can_sleep(false)
                    .build();
                let collider =
                    ColliderBuilder::capsule_y((0.5 * g.wheel_width_m).max(1e-3) as f32, r as f32)
                        .density(0.0)
                        .friction(mu)
                        .build();
                let (body, collider) = world.insert(body, collider);
                let joint = RevoluteJointBuilder::new(Vector::Y)
                    .local_anchor1(local)
                    .local_anchor2(Vector::ZERO)
                    .contacts_enabled(false)
                    .motor_model(MotorModel::ForceBased)
                    .motor_velocity(0.0, settings.motor_gain_nms_per_rad as f32)
                    .motor_max_force(settings.wheel_torque_max_nm as f32);
                let joint = world.insert_impulse_joint(chassis, body, joint);
                wheels.push(Wheel {
                    collider,
                    body,
                    joint,
                    left,
                });
            }
        }
        Self {
            world,
            chassis,
            ground,
            far_ground,
            wheels,
            settings,
            time_s: 0.0,
        }
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The physics settings.
    pub fn settings(&self) -> &PhysicsSettings {
        &self.settings
    }

    /// Sets the wheel-speed targets of each side's motors, rad/s of the wheel.
    pub fn set_wheel_targets(&mut self, left_radps: f64, right_radps: f64) {
        let gain = self.settings.motor_gain_nms_per_rad as f32;
        for w in &self.wheels {
            let target = if w.left { left_radps } else { right_radps };
            if let Some(j) = self.world.impulse_joints.get_mut(w.joint, false) {
                j.data
                    .set_motor_velocity(JointAxis::AngX, target as f32, gain);
            }
        }
    }

    /// Re-tilts gravity to a new slope (for slowly ramped static tests).
    pub fn set_slope(&mut self, slope_rad: f64) {
        self.settings.slope_rad = slope_rad;
        self.world.gravity = v3(G_MPS2 * slope_rad.sin(), 0.0, -G_MPS2 * slope_rad.cos());
    }

    /// Advances one time step.
    pub fn step(&mut self) {
        self.world.step();
        self.time_s += self.settings.dt_s;
    }

    /// Mean spin rate of each side's wheels relative to the chassis, rad/s
    /// (what the encoders measure).
    pub fn wheel_spin_radps(&self) -> (f64, f64) {
        let Some(ch) = self.world.bodies.get(self.chassis) else {
            return (0.0, 0.0);
        };
        let axle = *ch.rotation() * Vector::Y;
        let (mut l, mut r, mut nl, mut nr) = (0.0, 0.0, 0.0, 0.0);
        for w in &self.wheels {
            if let Some(b) = self.world.bodies.get(w.body) {
                let rel = (b.angvel() - ch.angvel()).dot(axle) as f64;
                if w.left {
                    l += rel;
                    nl += 1.0;
                } else {
                    r += rel;
                    nr += 1.0;
                }
            }
        }
        (l / f64::max(nl, 1.0), r / f64::max(nr, 1.0))
    }

    /// Ground truth of the chassis.
    pub fn truth(&self) -> Truth {
        let Some(ch) = self.world.bodies.get(self.chassis) else {
            return Truth {
                position_m: [0.0; 3],
                yaw_rad: 0.0,
                tilt_rad: 0.0,
                lean: RollDirection::Right,
                orientation: [0.0, 0.0, 0.0, 1.0],
                linvel_mps: [0.0; 3],
                angvel_radps: [0.0; 3],
                wheels_in_contact: 0,
            };
        };
        let q = *ch.rotation();
        let up = q * Vector::Z;
        let fwd = q * Vector::X;
        let left = q * Vector::Y;
        let p = ch.translation();
        let lv = ch.linvel();
        let av = ch.angvel();
        let in_contact = self
            .wheels
            .iter()
            .filter(|w| {
                [Some(self.ground), self.far_ground]
                    .into_iter()
                    .flatten()
                    .any(|g| {
                        self.world
                            .narrow_phase
                            .contact_pair(w.collider, g)
                            .is_some_and(|c| c.has_any_active_contact())
                    })
            })
            .count();
        Truth {
            position_m: [p.x as f64, p.y as f64, p.z as f64],
            yaw_rad: (fwd.y as f64).atan2(fwd.x as f64),
            tilt_rad: (up.z as f64).clamp(-1.0, 1.0).acos(),
            lean: RollDirection::of_lean(fwd.z as f64, left.z as f64),
            orientation: [q.x as f64, q.y as f64, q.z as f64, q.w as f64],
            linvel_mps: [lv.x as f64, lv.y as f64, lv.z as f64],
            angvel_radps: [av.x as f64, av.y as f64, av.z as f64],
            wheels_in_contact: in_contact,
        }
    }

    /// Number of wheels.
    pub fn wheel_count(&self) -> usize {
        self.wheels.len()
    }
}
