//! Rotations for poses and clips: unit quaternions (w, x, y, z), as MuJoCo stores them.

/// A 3-vector.
pub type Vec3 = [f64; 3];

/// A quaternion `w + xi + yj + zk`; rotations use unit ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Quat {
    pub const IDENTITY: Quat = Quat::new(1.0, 0.0, 0.0, 0.0);

    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Self {
        Self { w, x, y, z }
    }

    /// From MuJoCo's `[w, x, y, z]` layout.
    pub const fn from_array(q: [f64; 4]) -> Self {
        Self::new(q[0], q[1], q[2], q[3])
    }

    pub const fn to_array(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// The rotation by `angle` radians about the unit `axis`.
    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Self {
        let (s, c) = (0.5 * angle).sin_cos();
        Self::new(c, axis[0] * s, axis[1] * s, axis[2] * s)
    }

    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }

    pub fn dot(self, o: Quat) -> f64 {
        self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub fn normalized(self) -> Self {
        let n = self.norm();
        Self::new(self.w / n, self.x / n, self.y / n, self.z / n)
    }

    pub fn conjugate(self) -> Self {
        Self::new(self.w, -self.x, -self.y, -self.z)
    }

    /// `v` rotated by this unit quaternion.
    pub fn rotate(self, v: Vec3) -> Vec3 {
        let u = [self.x, self.y, self.z];
        let t = scale(cross(u, v), 2.0);
        add(add(v, scale(t, self.w)), cross(u, t))
    }

    /// The rotation angle in [0, π] of this unit quaternion.
    pub fn angle(self) -> f64 {
        let v = (self.x * self.x + self.y * self.y + self.z * self.z).sqrt();
        2.0 * v.atan2(self.w.abs())
    }

    /// The angle in [0, π] of the rotation that takes `self` to `other`.
    pub fn angle_to(self, other: Quat) -> f64 {
        (self.conjugate() * other).angle()
    }

    /// The rotation vector (axis × angle, angle in [0, π]).
    pub fn to_rotation_vector(self) -> Vec3 {
        let q = if self.w < 0.0 { self.neg() } else { self };
        let v = (q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
        if v < 1e-12 {
            return [2.0 * q.x, 2.0 * q.y, 2.0 * q.z];
        }
        let k = 2.0 * v.atan2(q.w) / v;
        [q.x * k, q.y * k, q.z * k]
    }

    fn neg(self) -> Self {
        Self::new(-self.w, -self.x, -self.y, -self.z)
    }

    /// Spherical interpolation along the shorter arc, `t` in [0, 1].
    pub fn slerp(self, other: Quat, t: f64) -> Self {
        let mut cos = self.dot(other);
        let other = if cos < 0.0 {
            cos = -cos;
            other.neg()
        } else {
            other
        };
        if cos > 1.0 - 1e-9 {
            // Nearly equal: linear interpolation is exact to rounding.
            return Self::new(
                self.w + t * (other.w - self.w),
                self.x + t * (other.x - self.x),
                self.y + t * (other.y - self.y),
                self.z + t * (other.z - self.z),
            )
            .normalized();
        }
        let theta = cos.acos();
        let sin = theta.sin();
        let (a, b) = (((1.0 - t) * theta).sin() / sin, (t * theta).sin() / sin);
        Self::new(
            a * self.w + b * other.w,
            a * self.x + b * other.x,
            a * self.y + b * other.y,
            a * self.z + b * other.z,
        )
    }

    /// The intrinsic x-y-z Euler angles `(a, b, c)` with `self = qx(a)·qy(b)·qz(c)`: the three
    /// hinges of a spherical joint, applied in that order. `b` lies in [−π/2, π/2].
    pub fn to_euler_xyz(self) -> Vec3 {
        let q = self.normalized();
        let (w, x, y, z) = (q.w, q.x, q.y, q.z);
        // Entries of the rotation matrix R = Rx(a)·Ry(b)·Rz(c).
        let r02 = 2.0 * (x * z + w * y);
        let r12 = 2.0 * (y * z - w * x);
        let r22 = 1.0 - 2.0 * (x * x + y * y);
        let r01 = 2.0 * (x * y - w * z);
        let r00 = 1.0 - 2.0 * (y * y + z * z);
        let b = r02.clamp(-1.0, 1.0).asin();
        let a = (-r12).atan2(r22);
        let c = (-r01).atan2(r00);
        [a, b, c]
    }

    /// Both intrinsic x-y-z Euler triples of this rotation: [`Quat::to_euler_xyz`]'s, with `b`
    /// in [−π/2, π/2], and `(a + π, π − b, c + π)` (each wrapped into (−π, π]), the same
    /// rotation with `b` past ±π/2. A hinge chain whose middle hinge bends past 90° (a hip
    /// flexed into a tuck) can only follow the second one within its limits.
    pub fn euler_xyz_branches(self) -> [Vec3; 2] {
        let [a, b, c] = self.to_euler_xyz();
        let other = [
            wrap_angle(a + std::f64::consts::PI),
            wrap_angle(std::f64::consts::PI - b),
            wrap_angle(c + std::f64::consts::PI),
        ];
        [[a, b, c], other]
    }

    /// `qx(a)·qy(b)·qz(c)`, the inverse of [`Quat::to_euler_xyz`].
    pub fn from_euler_xyz(angles: Vec3) -> Self {
        let qx = Self::from_axis_angle([1.0, 0.0, 0.0], angles[0]);
        let qy = Self::from_axis_angle([0.0, 1.0, 0.0], angles[1]);
        let qz = Self::from_axis_angle([0.0, 0.0, 1.0], angles[2]);
        qx * qy * qz
    }

    /// The first two columns of the rotation matrix (the rotated x and z axes for the AMP
    /// "tangent + normal" encoding): `(R·x̂, R·ẑ)`.
    pub fn tangent_normal(self) -> (Vec3, Vec3) {
        (self.rotate([1.0, 0.0, 0.0]), self.rotate([0.0, 0.0, 1.0]))
    }

    /// The heading: the yaw of the rotated x axis about world z.
    pub fn heading(self) -> f64 {
        let forward = self.rotate([1.0, 0.0, 0.0]);
        forward[1].atan2(forward[0])
    }

    /// The heading read off the rotated y axis (the root's left) instead: the yaw that turns
    /// world y onto its projection on the floor, in (−π, π]. The same as [`Quat::heading`] for
    /// a yaw alone; unlike it, unchanged by a pitch about y, which points x up or down.
    pub fn lateral_heading(self) -> f64 {
        let left = self.rotate([0.0, 1.0, 0.0]);
        // Left is +90° from forward: (−sin ψ, cos ψ) for a yaw ψ.
        (-left[0]).atan2(left[1])
    }
}

/// The Hamilton product `a · b`: the rotation `b` first, then `a`.
impl std::ops::Mul for Quat {
    type Output = Quat;

    fn mul(self, o: Quat) -> Quat {
        Quat::new(
            self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        )
    }
}

pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale(a: Vec3, k: f64) -> Vec3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// The length of `a`.
pub fn norm(a: Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn lerp(a: Vec3, b: Vec3, t: f64) -> Vec3 {
    add(a, scale(sub(b, a), t))
}

/// The angular velocity that turns `from` into `to` in `dt` seconds, in the world frame.
pub fn angular_velocity(from: Quat, to: Quat, dt: f64) -> Vec3 {
    scale((to * from.conjugate()).to_rotation_vector(), 1.0 / dt)
}

/// The signed horizontal distance (x, y) of `point` from the line through `origin` along
/// `direction`, positive to the left of the direction; `None` when `direction` is no longer
/// than 1 µm (or not finite), so there is no line to be beside.
pub fn left_of_line(direction: [f64; 2], origin: [f64; 2], point: [f64; 2]) -> Option<f64> {
    let length = direction[0].hypot(direction[1]);
    if length.is_nan() || length <= 1e-6 {
        return None;
    }
    let offset = [point[0] - origin[0], point[1] - origin[1]];
    // The z component of direction × offset, over |direction|: the perpendicular distance.
    Some((direction[0] * offset[1] - direction[1] * offset[0]) / length)
}

/// An angle (or a difference of angles) brought into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = (a + PI).rem_euclid(TAU) - PI;
    if wrapped == -PI { PI } else { wrapped }
}

/// The angle (degrees, 0 to 180) between the horizontal vector `v` and the direction
/// `direction` (yaw, rad): how far off a heading a velocity or a displacement points.
pub fn angle_off_deg(v: [f64; 2], direction: f64) -> f64 {
    wrap_angle(direction - v[1].atan2(v[0])).abs().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_keeps_angles_in_the_half_open_circle() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn distances_from_a_line_are_signed_and_ignore_progress_along_it() {
        let close = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-12);
        // A line along (3, 4) through (1, 1): 2 m ahead on it is 0, 1 m to its left +1.
        let (direction, origin) = ([3.0, 4.0], [1.0, 1.0]);
        assert!(close(left_of_line(direction, origin, [2.2, 2.6]), 0.0));
        assert!(close(
            left_of_line(direction, origin, [1.0 - 0.8, 1.0 + 0.6]),
            1.0
        ));
        assert!(close(
            left_of_line(direction, origin, [1.0 + 0.8, 1.0 - 0.6]),
            -1.0
        ));
        assert_eq!(left_of_line([0.0, 0.0], origin, [5.0, 5.0]), None);
        assert_eq!(left_of_line([f64::NAN, 1.0], origin, [5.0, 5.0]), None);
    }

    fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < tol)
    }

    #[test]
    fn rotation_of_x_about_z_gives_y() {
        let q = Quat::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        assert!(close(q.rotate([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], 1e-12));
        assert!((q.heading() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn the_lateral_heading_ignores_a_pitch_that_turns_the_forward_heading_round() {
        use std::f64::consts::PI;
        let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], 0.4);
        for pitch in [0.0, 0.5, 1.4, 1.7, 2.5, PI - 0.01] {
            let q = yaw * Quat::from_axis_angle([0.0, 1.0, 0.0], -pitch);
            assert!((q.lateral_heading() - 0.4).abs() < 1e-12, "pitch {pitch}");
        }
        // Forward, the heading turns half round once x points past straight up.
        let up = yaw * Quat::from_axis_angle([0.0, 1.0, 0.0], -1.4);
        let over = yaw * Quat::from_axis_angle([0.0, 1.0, 0.0], -1.7);
        assert!((up.heading() - 0.4).abs() < 1e-9);
        assert!(
            (over.heading() - (0.4 - PI)).abs() < 1e-9,
            "{}",
            over.heading()
        );
        // A yaw alone reads the same either way, round the whole circle.
        for psi in [-3.0, -1.2, 0.0, 2.0, 3.1] {
            let q = Quat::from_axis_angle([0.0, 0.0, 1.0], psi);
            assert!((q.lateral_heading() - q.heading()).abs() < 1e-12, "{psi}");
        }
    }

    #[test]
    fn euler_round_trip_and_order() {
        let angles = [0.3, -0.7, 1.1];
        let q = Quat::from_euler_xyz(angles);
        assert!(close(q.to_euler_xyz(), angles, 1e-12));
        // x first, in the intrinsic sense: the product is qx·qy·qz, not qz·qy·qx.
        let other_order = Quat::from_axis_angle([0.0, 0.0, 1.0], 1.1)
            * Quat::from_axis_angle([0.0, 1.0, 0.0], -0.7)
            * Quat::from_axis_angle([1.0, 0.0, 0.0], 0.3);
        assert!((q.dot(other_order).abs() - 1.0).abs() > 1e-3);
    }

    #[test]
    fn both_euler_branches_are_the_same_rotation() {
        use std::f64::consts::{FRAC_PI_2, PI};
        // A hip flexed 110° with a little abduction and twist: the principal triple puts the
        // x and z hinges near ±π, the other keeps them small with b past −π/2.
        let tuck = Quat::from_euler_xyz([0.1, -1.92, 0.05]);
        let [principal, other] = tuck.euler_xyz_branches();
        assert!(
            principal[1] >= -FRAC_PI_2 && principal[0].abs() > 2.5,
            "{principal:?}"
        );
        assert!(close(other, [0.1, -1.92, 0.05], 1e-9), "{other:?}");
        for angles in [
            [0.3, -0.7, 1.1],
            [-2.9, 0.2, 3.0],
            [1.0, 1.5, -0.4],
            [0.0, 0.0, 0.0],
        ] {
            let q = Quat::from_euler_xyz(angles);
            for branch in q.euler_xyz_branches() {
                let back = Quat::from_euler_xyz(branch);
                assert!(
                    (back.dot(q).abs() - 1.0).abs() < 1e-12,
                    "{angles:?} → {branch:?}"
                );
                assert!(branch.iter().all(|x| x.abs() <= PI));
            }
        }
    }

    #[test]
    fn slerp_halfway_halves_the_angle_and_takes_the_short_arc() {
        let a = Quat::IDENTITY;
        let b = Quat::from_axis_angle([0.0, 1.0, 0.0], 1.0);
        assert!((a.slerp(b, 0.5).angle() - 0.5).abs() < 1e-12);
        let flipped = Quat::new(-b.w, -b.x, -b.y, -b.z);
        assert!((a.slerp(flipped, 0.5).angle() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn angular_velocity_recovers_a_constant_spin() {
        let omega: Vec3 = [0.2, -0.4, 0.9];
        let dt = 0.01;
        let from = Quat::from_axis_angle([0.6, 0.0, 0.8], 0.5);
        let n = norm(omega);
        let step = Quat::from_axis_angle(scale(omega, 1.0 / n), n * dt);
        let to = step * from;
        assert!(close(angular_velocity(from, to, dt), omega, 1e-9));
    }
}
