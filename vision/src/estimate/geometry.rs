//! Pose geometry of the estimator: the f32 pose hypothesis, absolute orientation of point
//! sets (Kabsch/Horn), a small PnP (Gauss–Newton on the reprojection error), and the error
//! metrics of the reports.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use camera::pinhole::Camera;

/// A pose hypothesis: Σ_R in Σ_C (translation in m), f32.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    /// Translation, m.
    pub(crate) t: Vector3<f32>,
    /// Orientation.
    pub(crate) q: UnitQuaternion<f32>,
}

impl Pose {
    pub(crate) fn from_iso(p: &Isometry3<f64>) -> Self {
        Self {
            t: p.translation.vector.cast(),
            q: p.rotation.cast(),
        }
    }

    pub(crate) fn to_iso(self) -> Isometry3<f64> {
        // Unit in f64 too (an f32 unit quaternion is unit to about 1e-7).
        let mut q: UnitQuaternion<f64> = self.q.cast();
        q.renormalize();
        Isometry3::from_parts(Translation3::from(self.t.cast::<f64>()), q)
    }
}

/// Orientation of a target frame (x away from the camera, y left, z up) in the optical frame
/// when it faces the camera squarely.
pub fn facing_camera() -> UnitQuaternion<f64> {
    camera::pinhole::optical_in_head().inverse()
}

/// Rigid transform taking `model` points onto `seen` points in the least-squares sense
/// (Kabsch/Horn); `None` with fewer than three points or a degenerate configuration.
pub(crate) fn kabsch(model: &[Vector3<f32>], seen: &[Vector3<f32>]) -> Option<Pose> {
    if model.len() < 3 {
        return None;
    }
    let n = model.len() as f64;
    let mc = model.iter().map(|v| v.cast::<f64>()).sum::<Vector3<f64>>() / n;
    let sc = seen.iter().map(|v| v.cast::<f64>()).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::<f64>::zeros();
    for (m, s) in model.iter().zip(seen) {
        cov += (s.cast::<f64>() - sc) * (m.cast::<f64>() - mc).transpose();
    }
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (u * vt).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt;
    let q = UnitQuaternion::from_matrix(&r);
    let t = sc - q * mc;
    let pose = Isometry3::from_parts(Translation3::from(t), q);
    (t.z > 0.0).then(|| Pose::from_iso(&pose))
}

/// Gauss–Newton on the reprojection error of the model points `model` (Σ_R) against image
/// points `seen` (pixels), from `start`; returns `start` if it does not improve or puts Σ_R's
/// origin behind the camera (one marker: the model is about its origin).
pub(crate) fn pnp(start: Pose, model: &[Vector3<f32>], seen: &[(f32, f32)], cam: &Camera) -> Pose {
    if model.len() < 3 {
        return start;
    }
    let (pose, cost, start_cost) = gauss_newton(&start.to_iso(), model, seen, cam);
    if cost < start_cost && pose.translation.z > 0.0 {
        Pose::from_iso(&pose)
    } else {
        start
    }
}

/// Ten Gauss–Newton steps (a little damped) on the reprojection error of the model points
/// `model` (Σ_R) against image points `seen` (pixels) from `start` (C_T_R): the pose reached,
/// its cost and the start's (sums of squared pixel errors). `start` itself with fewer than
/// three points.
pub(crate) fn gauss_newton(
    start: &Isometry3<f64>,
    model: &[Vector3<f32>],
    seen: &[(f32, f32)],
    cam: &Camera,
) -> (Isometry3<f64>, f64, f64) {
    let residuals = |p: &Isometry3<f64>, out: &mut Vec<f64>| {
        out.clear();
        for (m, &(u, v)) in model.iter().zip(seen) {
            let q = p * Point3::from(m.cast::<f64>());
            let z = q.z.max(1e-3);
            out.push(cam.fx * q.x / z + cam.cx - f64::from(u));
            out.push(cam.fy * q.y / z + cam.cy - f64::from(v));
        }
    };
    let step = |p: &Isometry3<f64>, d: &[f64]| {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]));
        Isometry3::from_parts(
            Translation3::from(p.translation.vector + Vector3::new(d[0], d[1], d[2])),
            rot * p.rotation,
        )
    };
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let mut pose = *start;
    let (mut r0, mut r1) = (Vec::new(), Vec::new());
    residuals(&pose, &mut r0);
    let start_cost = cost(&r0);
    if model.len() < 3 {
        return (pose, start_cost, start_cost);
    }
    let m = r0.len();
    let mut jac = nalgebra::DMatrix::<f64>::zeros(m, 6);
    for _ in 0..10 {
        residuals(&pose, &mut r0);
        for k in 0..6 {
            let mut d = [0.0; 6];
            d[k] = 1e-6;
            residuals(&step(&pose, &d), &mut r1);
            for i in 0..m {
                jac[(i, k)] = (r1[i] - r0[i]) / 1e-6;
            }
        }
        let jt = jac.transpose();
        // A little damping keeps depth from running off when the points are few.
        let normal = &jt * &jac + nalgebra::DMatrix::<f64>::identity(6, 6) * 1e-3;
        let rhs = -(&jt * nalgebra::DVector::from_column_slice(&r0));
        let Some(d) = normal.cholesky().map(|c| c.solve(&rhs)) else {
            break;
        };
        pose = step(&pose, d.as_slice());
    }
    residuals(&pose, &mut r0);
    (pose, cost(&r0), start_cost)
}

/// Rotation angle between two orientations, rad (for error reports).
pub fn rotation_error(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

/// Distance between the origins of two poses, m (for error reports).
pub fn position_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (Point3::from(a.translation.vector) - Point3::from(b.translation.vector)).norm()
}
