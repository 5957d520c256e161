//! ψ without a camera: the head pose relative to the target taken from the plant's true head
//! pose (`--source truth`). The in-process runner and the vision process share this.

use common::msg::{HeadPoseMsg, PlantState, PoseSource};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// The plant's true head pose in the world, W_T_H, from a state message.
pub fn head_in_world(state: &PlantState) -> Isometry3<f64> {
    let [w, x, y, z] = state.head_orientation;
    let p = state.head_position;
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// The true ψ of a state: the head's pose in the target frame, R_T_H = (W_T_R)⁻¹ W_T_H, as a
/// valid message with quality 1 (stamps and `seq` are the caller's).
pub fn truth_psi(state: &PlantState, scene: &common::Scene) -> HeadPoseMsg {
    let r_t_h = scene.target_pose().inverse() * head_in_world(state);
    let q = r_t_h.rotation.quaternion();
    let position = [
        r_t_h.translation.x,
        r_t_h.translation.y,
        r_t_h.translation.z,
    ];
    let orientation = [q.w, q.i, q.j, q.k];
    HeadPoseMsg {
        state_seq: state.seq,
        t_sim_capture: state.t_sim,
        position,
        orientation,
        truth_position: position,
        truth_orientation: orientation,
        quality: 1.0,
        valid: 1,
        source: PoseSource::Truth as u8,
        ..HeadPoseMsg::default()
    }
}
