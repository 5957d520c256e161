//! The head camera: renders a known target from the head pose and estimates ψ(t) from the
//! image alone by model-based matching (lands with the vision issue).
//!
//! Until then this crate only names the pose the estimator will produce.

/// A head pose estimate: position in m and orientation as a unit quaternion (w, x, y, z),
/// both of the target frame Σ_R seen from the head camera frame Σ_H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// Target position in the camera frame, m.
    pub position: [f64; 3],
    /// Target orientation in the camera frame, unit quaternion (w, x, y, z).
    pub orientation: [f64; 4],
}
