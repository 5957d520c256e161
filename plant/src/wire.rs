//! The plant's side of the wire contract: its state as a [`common::msg::PlantState`], and the
//! per-period log record. The plant process and the in-process runner share these.

use common::msg::{state_flags, PlantState as StateMsg, NO_SEQ};
use common::N_JOINTS;
use nalgebra::{Rotation3, UnitQuaternion};

use crate::sim::{side_index, FootContact};
use crate::Plant;

/// The current state of `plant` as message number `seq` (stamps left 0 for the caller).
pub fn state_message(plant: &Plant, seq: u64) -> StateMsg {
    let s = &plant.state;
    let (hp, hr) = plant.head_pose();
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(hr));
    let q = q.quaternion();
    let mut m = StateMsg {
        seq,
        t_sim: s.t,
        q: s.joints(),
        qd: s.joint_rates(),
        base: [s.q[0], s.q[1]],
        base_vel: [s.qd[0], s.qd[1]],
        t_switch: s.t_switch,
        head_position: [hp.x, hp.y, hp.z],
        head_orientation: [q.w, q.i, q.j, q.k],
        torque_seq_applied: NO_SEQ,
        steps: s.switches,
        support: StateMsg::support_code(s.support),
        contact_phase: [s.contact[0].phase as u8, s.contact[1].phase as u8],
        ..StateMsg::default()
    };
    if s.fall.is_some() {
        m.flags |= state_flags::FALLEN;
    }
    m
}

/// One row of the plant log (`log.csv`): the state after a period and the torque applied.
#[derive(Debug, Clone, Copy)]
pub struct LogRecord {
    /// Simulation time, s.
    pub t: f64,
    /// 0 right foot supports, 1 left.
    pub support: u8,
    /// Support switches so far.
    pub switches: u32,
    /// Base x, z of joint 1's origin, m.
    pub base: [f64; 2],
    /// q1..q17, rad.
    pub q: [f64; N_JOINTS],
    /// q̇1..q̇17, rad/s.
    pub qd: [f64; N_JOINTS],
    /// Torque applied in the period that starts at this state, N·m (after clamping).
    pub tau: [f64; N_JOINTS],
    /// Head reference point, world, m.
    pub head: [f64; 3],
    /// Contacts by physical foot (right, left).
    pub contact: [FootContact; 2],
    /// The plant applied its fallback instead of a controller's torque.
    pub fallback: bool,
}

impl LogRecord {
    /// The record of `plant`'s current state with the torque about to be applied.
    pub fn capture(plant: &Plant, tau: &[f64; N_JOINTS], fallback: bool) -> Self {
        let s = &plant.state;
        let (head, _) = plant.head_pose();
        let (applied, _) = plant.clamp_torque(tau);
        Self {
            t: s.t,
            support: side_index(s.support) as u8,
            switches: s.switches,
            base: [s.q[0], s.q[1]],
            q: s.joints(),
            qd: s.joint_rates(),
            tau: applied,
            head: [head.x, head.y, head.z],
            contact: s.contact,
            fallback,
        }
    }
}

impl common::csvlog::CsvRecord for LogRecord {
    fn header() -> String {
        let mut h = vec![
            "t".to_string(),
            "support".into(),
            "switches".into(),
            "base_x".into(),
            "base_z".into(),
        ];
        for p in ["q", "qd", "tau"] {
            for i in 1..=N_JOINTS {
                h.push(format!("{p}{i}"));
            }
        }
        for p in ["head_x", "head_y", "head_z"] {
            h.push(p.into());
        }
        for f in ["right", "left"] {
            for k in [
                "phase", "fn_heel", "fn_toe", "ft_heel", "ft_toe", "slide", "lowest",
            ] {
                h.push(format!("{f}_{k}"));
            }
        }
        h.push("fallback".into());
        h.join(",")
    }

    fn write_row(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let side = if self.support == 0 { "right" } else { "left" };
        write!(
            w,
            "{},{side},{},{},{}",
            self.t, self.switches, self.base[0], self.base[1]
        )?;
        for v in self.q.iter().chain(&self.qd).chain(&self.tau) {
            write!(w, ",{v}")?;
        }
        write!(w, ",{},{},{}", self.head[0], self.head[1], self.head[2])?;
        for c in &self.contact {
            write!(
                w,
                ",{},{},{},{},{},{},{}",
                c.phase.name(),
                c.normal[0],
                c.normal[1],
                c.friction[0],
                c.friction[1],
                c.slide_speed,
                c.lowest
            )?;
        }
        write!(w, ",{}", u8::from(self.fallback))
    }
}
