//! Where the IMU sits on the body: quaternion helpers and the static
//! transform tree (`/tf_static`, tf2_msgs/TFMessage) that gives the
//! `base_link` → IMU-frame rotation when the config does not. No DDS here.

/// Hamilton product `a ⊗ b` of quaternions stored `[x, y, z, w]`.
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// The conjugate (the inverse of a unit quaternion).
pub fn conj(q: [f64; 4]) -> [f64; 4] {
    [-q[0], -q[1], -q[2], q[3]]
}

/// The rotation of roll, pitch, yaw about the fixed x, y, z axes (a URDF
/// joint's `rpy`, tf's `setRPY`): `q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)`.
pub fn quat_from_rpy([roll, pitch, yaw]: [f64; 3]) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    quat_mul(
        [0.0, 0.0, sy, cy],
        quat_mul([0.0, sp, 0.0, cp], [sr, 0.0, 0.0, cr]),
    )
}

/// `v` rotated by the unit quaternion `q`: `q ⊗ v ⊗ q*`.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let r = quat_mul(quat_mul(q, [v[0], v[1], v[2], 0.0]), conj(q));
    [r[0], r[1], r[2]]
}

/// At most this many frames are kept (a robot's static tree has tens).
pub const MAX_FRAMES: usize = 256;
/// At most this many parent hops from a frame to the body.
pub const MAX_DEPTH: usize = 16;

/// The static transforms seen: each child frame with its parent and the
/// rotation of the child in the parent (tf: every frame has one parent).
#[derive(Clone, Debug, Default)]
pub struct StaticTree {
    edges: Vec<(String, String, [f64; 4])>,
}

impl StaticTree {
    /// Records `parent` → `child` with rotation `q` (child in parent),
    /// replacing the child's earlier edge. A non-finite or non-unit
    /// rotation, an empty or over-long name, or a tree already at
    /// [`MAX_FRAMES`] is ignored (false).
    pub fn insert(&mut self, parent: &str, child: &str, q: [f64; 4]) -> bool {
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        let ok_name = |n: &str| !n.is_empty() && n.len() <= 256;
        let unit = norm.is_finite() && (norm - 1.0).abs() < 0.01;
        if !(unit && ok_name(parent) && ok_name(child)) {
            return false;
        }
        let q = q.map(|c| c / norm);
        let parent = parent.trim_start_matches('/');
        let child = child.trim_start_matches('/');
        if let Some(e) = self.edges.iter_mut().find(|e| e.1 == child) {
            *e = (parent.into(), child.into(), q);
            return true;
        }
        if self.edges.len() >= MAX_FRAMES {
            return false;
        }
        self.edges.push((parent.into(), child.into(), q));
        true
    }

    /// The rotation of `frame` in `body` (`q_body_frame`), composed along
    /// the parent chain from `frame` up to `body`; `None` when the chain
    /// does not reach `body` within [`MAX_DEPTH`] hops.
    pub fn rotation(&self, body: &str, frame: &str) -> Option<[f64; 4]> {
        let mut q = [0.0, 0.0, 0.0, 1.0];
        let mut at = frame.trim_start_matches('/');
        for _ in 0..=MAX_DEPTH {
            if at == body {
                return Some(q);
            }
            let (parent, _, q_parent_at) = self.edges.iter().find(|e| e.1 == at)?;
            q = quat_mul(*q_parent_at, q);
            at = parent;
        }
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn rotations_match_hand_computed_cases() {
        // Yaw 90 deg takes x to y; roll 90 deg takes y to z.
        assert!(close(
            rotate(quat_from_rpy([0.0, 0.0, FRAC_PI_2]), [1.0, 0.0, 0.0]),
            [0.0, 1.0, 0.0]
        ));
        assert!(close(
            rotate(quat_from_rpy([FRAC_PI_2, 0.0, 0.0]), [0.0, 1.0, 0.0]),
            [0.0, 0.0, 1.0]
        ));
        // Fixed axes, roll first: y -> (roll 90) z -> (yaw 90) z.
        assert!(close(
            rotate(quat_from_rpy([FRAC_PI_2, 0.0, FRAC_PI_2]), [0.0, 1.0, 0.0]),
            [0.0, 0.0, 1.0]
        ));
    }

    #[test]
    fn a_chain_of_static_transforms_composes_to_the_body() {
        // base_link -> top_plate (yaw 90) -> imu_0_link (roll 90):
        // the IMU's y axis is the plate's z, which is the body's z.
        let mut t = StaticTree::default();
        assert!(t.insert(
            "base_link",
            "top_plate",
            quat_from_rpy([0.0, 0.0, FRAC_PI_2])
        ));
        assert!(t.insert(
            "top_plate",
            "/imu_0_link",
            quat_from_rpy([FRAC_PI_2, 0.0, 0.0])
        ));
        let q = t.rotation("base_link", "imu_0_link").unwrap();
        assert!(close(rotate(q, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
        // The IMU's x is the plate's x, the body's y.
        assert!(close(rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert_eq!(t.rotation("base_link", "camera"), None);
        assert_eq!(t.rotation("map", "imu_0_link"), None);
    }

    #[test]
    fn bad_transforms_are_ignored_and_a_cycle_ends() {
        let mut t = StaticTree::default();
        assert!(!t.insert("base_link", "imu", [f64::NAN, 0.0, 0.0, 1.0]));
        assert!(!t.insert("base_link", "imu", [0.0, 0.0, 0.0, 0.0]));
        assert!(!t.insert("", "imu", [0.0, 0.0, 0.0, 1.0]));
        assert!(t.insert("a", "b", [0.0, 0.0, 0.0, 1.0]));
        assert!(t.insert("b", "a", [0.0, 0.0, 0.0, 1.0]));
        assert_eq!(t.rotation("base_link", "a"), None);
    }
}
