//! The simulator's ground truth, for evaluation only: what no sensor of the robot measures.
//!
//! [`Truth`] goes to `{domain}/eval/truth`, published by the plant every period, for
//! statistics, reports and viewers. The type lives in the plant crate on purpose: the
//! controller and vision crates do not depend on it (a test checks their dependency trees),
//! so neither can subscribe to the truth; a fixed-size message of another layout would be
//! refused by iceoryx2.
//!
//! The motion capture ([`Mocap`]) is the one other user: with `camera.source = "truth"`
//! the plant itself publishes the exact ψ on `{domain}/vision/psi`, like a motion-capture
//! system in a lab, instead of rendering camera frames.

use common::msg::{pose_from_wire, pose_to_wire, HeadPose, PoseSource, NO_SEQ};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};

use sim::Plant;

common::wire_message! {
    /// The simulator's ground truth after one step: plant → statistics and reports only.
    ///
    /// Service `{domain}/eval/truth`. Never read by the controller or the estimator.
    #[topic(EvalTruth)]
    pub struct Truth {
        /// `PlantState::run_id` of the run.
        pub run_id: u64,
        /// `PlantState::seq` of the state this truth belongs to.
        pub seq: u64,
        /// Simulation time, s.
        pub t_sim: f64,
        /// When this sample was published, `CLOCK_MONOTONIC` ns.
        pub stamp_publish_ns: u64,
        /// World position `[x, z]` of joint 1's origin (the supporting foot's contact point),
        /// m: the planar floating base. It slides along x while the support foot slips.
        pub base: [f64; 2],
        /// World velocity `[ẋ, ż]` of joint 1's origin, m/s.
        pub base_vel: [f64; 2],
        /// True head position in the world frame, m (link 17's frame origin).
        pub head_position: [f64; 3],
        /// True head orientation in the world frame, unit quaternion `[w, x, y, z]` rotating
        /// head-frame vectors into world-frame vectors.
        pub head_orientation: [f64; 4],
    }
}

const _: () = assert!(core::mem::size_of::<Truth>() == 120);

impl Truth {
    /// The truth of `plant`'s current state, as state `seq` of run `run_id`.
    pub fn of(plant: &Plant, run_id: u64, seq: u64) -> Self {
        let s = &plant.state;
        let (head_position, head_orientation) = pose_to_wire(&head_in_world(plant));
        Self {
            run_id,
            seq,
            t_sim: s.t,
            base: [s.q[0], s.q[1]],
            base_vel: [s.qd[0], s.qd[1]],
            head_position,
            head_orientation,
            ..Self::default()
        }
    }

    /// The true head pose in the world, W_T_H.
    pub fn head(&self) -> Isometry3<f64> {
        pose_from_wire(self.head_position, self.head_orientation)
    }
}

/// The true head pose of `plant` in the world, W_T_H (link 17's frame).
pub fn head_in_world(plant: &Plant) -> Isometry3<f64> {
    let (p, r) = plant.head_pose();
    Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// The simulator's motion capture: the exact ψ of the head, optionally with white noise on
/// the position for noise studies (`camera.truth_noise_mm`).
#[derive(Debug, Clone)]
pub struct Mocap {
    scene: common::Scene,
    /// σ per axis (m) and seed.
    noise: Option<(f64, u64)>,
}

impl Mocap {
    /// The motion capture of `scene`'s target frame with the noise of `cfg`.
    pub fn new(cfg: &camera::CameraConfig, scene: &common::Scene) -> Self {
        Self {
            scene: scene.clone(),
            noise: (cfg.truth_noise_mm > 0.0).then_some((cfg.truth_noise_mm * 1e-3, cfg.seed)),
        }
    }

    /// ψ of a head at `head_in_world` (W_T_H) for state `state_seq` at `t_sim`: the head's
    /// pose in Σ_R, R_T_H = (W_T_R)⁻¹ W_T_H, as a valid message of quality 1 (the caller fills
    /// `seq`, `run_id` and the stamps).
    pub fn psi(&self, head_in_world: &Isometry3<f64>, state_seq: u64, t_sim: f64) -> HeadPose {
        let r_t_h = self.scene.target_pose().inverse() * head_in_world;
        let mut m = HeadPose {
            frame_seq: NO_SEQ,
            state_seq,
            t_sim_capture: t_sim,
            quality: 1.0,
            valid: 1,
            source: PoseSource::Truth as u8,
            ..HeadPose::default()
        };
        m.set_pose(&r_t_h);
        if let Some((sigma, seed)) = self.noise {
            let mut r =
                common::SplitMix64::new(seed ^ state_seq.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            for p in &mut m.position {
                *p += r.normal() * sigma;
            }
        }
        m
    }
}
