//! Rotation helpers shared by the controller and the task (quaternions are `[w, x, y, z]`).

use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3};

/// Rotation matrix of an axis-angle vector (axis · angle, rad); identity for a zero vector.
pub fn axis_angle_to_matrix(v: &Vector3<f64>) -> Matrix3<f64> {
    let angle = v.norm();
    if angle < 1e-12 {
        return Matrix3::identity();
    }
    let axis = Unit::new_unchecked(v / angle);
    *UnitQuaternion::from_axis_angle(&axis, angle).to_rotation_matrix().matrix()
}

/// Orientation error as robosuite computes it: ½ Σᵢ (cᵢ × dᵢ) over the columns of the current
/// (`c`) and desired (`d`) rotation matrices. Equals the axis-angle error for small errors.
pub fn orientation_error(desired: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    let mut e = Vector3::zeros();
    for i in 0..3 {
        e += current.column(i).cross(&desired.column(i));
    }
    0.5 * e
}

/// Row-major 3×3 (MuJoCo `xmat` layout) to a matrix.
pub fn mat_from_row_major(m: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(m)
}

/// Unit quaternion `[w, x, y, z]` of a rotation matrix.
pub fn matrix_to_quat(m: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(m);
    [q.w, q.i, q.j, q.k]
}

/// Rotation matrix of a quaternion `[w, x, y, z]` (normalised first).
pub fn quat_to_matrix(q: &[f64; 4]) -> Matrix3<f64> {
    let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    *uq.to_rotation_matrix().matrix()
}

/// Quaternion `[w, x, y, z]` of a rotation by `yaw` about world z.
pub fn yaw_quat(yaw: f64) -> [f64; 4] {
    let (s, c) = (0.5 * yaw).sin_cos();
    [c, 0.0, 0.0, s]
}

/// Heading (rad, in (−π, π]) of a body's local x axis projected on the world xy plane.
pub fn heading_of_x_axis(q: &[f64; 4]) -> f64 {
    let m = quat_to_matrix(q);
    m[(1, 0)].atan2(m[(0, 0)])
}

/// Wraps an angle to (−π, π]: the error of a direction (a wire's end).
pub fn wrap_pi(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let r = (a + pi).rem_euclid(2.0 * pi) - pi;
    if r <= -pi { r + 2.0 * pi } else { r }
}

/// Wraps an angle to (−π/2, π/2]: the error of a direction with 180° symmetry (a stick's axis).
pub fn wrap_half_pi(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut r = a.rem_euclid(pi);
    if r > pi / 2.0 {
        r -= pi;
    }
    r
}

/// Angle (rad) of the relative rotation between two rotation matrices.
pub fn rotation_angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let r = a.transpose() * b;
    ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn orientation_error_matches_axis_angle_for_small_rotations() {
        let v = Vector3::new(0.01, -0.02, 0.015);
        let e = orientation_error(&axis_angle_to_matrix(&v), &Matrix3::identity());
        assert!((e - v).norm() < 1e-5, "{e:?}");
    }

    #[test]
    fn quaternion_round_trip_and_heading() {
        let q = yaw_quat(0.7);
        let back = matrix_to_quat(&quat_to_matrix(&q));
        for (a, b) in q.iter().zip(back) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!((heading_of_x_axis(&q) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn half_pi_wrap_handles_the_stick_symmetry() {
        assert!((wrap_half_pi(PI) - 0.0).abs() < 1e-12);
        assert!((wrap_half_pi(PI + 0.1) - 0.1).abs() < 1e-12);
        assert!((wrap_half_pi(-0.1) + 0.1).abs() < 1e-12);
        assert!((wrap_half_pi(3.0 * PI / 4.0) + PI / 4.0).abs() < 1e-12);
    }

    #[test]
    fn rotation_angle_between_recovers_the_angle() {
        let a = axis_angle_to_matrix(&Vector3::new(0.0, 0.0, 0.3));
        assert!((rotation_angle_between(&Matrix3::identity(), &a) - 0.3).abs() < 1e-9);
    }
}
