//! The controller's side of the wire contract: an [`Observation`] from a
//! [`common::msg::PlantState`] and the newest ψ, and the per-period log of the law's terms.
//! The controller process and the in-process runner share these.

use common::msg::{HeadPoseMsg, InvalidCode, PlantState};
use common::N_JOINTS;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::{Observation, Psi, Terms};

/// ψ as the controller uses it (target in the head frame, H_T_R) from a message carrying the
/// head's pose in the target frame (R_T_H); `None` if the message is marked invalid.
pub fn psi_of(msg: &HeadPoseMsg) -> Option<Psi> {
    if msg.valid == 0 {
        return None;
    }
    let [w, x, y, z] = msg.orientation;
    let p = msg.position;
    let r_t_h = Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    );
    Some(Psi::from_isometry(&r_t_h.inverse()))
}

/// What the controller sees: the state message and the ψ to use (or none).
pub fn observation(
    state: &PlantState,
    psi: Option<&HeadPoseMsg>,
) -> Result<Observation, InvalidCode> {
    let support = state.support_side()?;
    let phases = state.contact_phases()?;
    let free = match support {
        common::Side::Right => phases[1],
        common::Side::Left => phases[0],
    };
    Ok(Observation {
        t: state.t_sim,
        t_switch: state.t_switch,
        support,
        switches: state.steps,
        q: state.q,
        qd: state.qd,
        free_foot: free,
        psi: psi.and_then(psi_of),
        psi_captured: psi.map_or(f64::NAN, |p| p.t_sim_capture),
    })
}

/// One row of the controller log (`controller.csv`): the law's terms for one state.
#[derive(Debug, Clone, Copy)]
pub struct TermsRecord {
    /// Simulation time of the state answered, s.
    pub t: f64,
    /// The terms.
    pub terms: Terms,
    /// ψ was missing or invalid and the last valid one was used.
    pub psi_stale: bool,
}

impl common::csvlog::CsvRecord for TermsRecord {
    fn header() -> String {
        let mut h = vec!["t".to_string()];
        for p in ["tau_h", "tau_t", "tau_w", "tau_g"] {
            for i in 1..=N_JOINTS {
                h.push(format!("{p}{i}"));
            }
        }
        h.extend([
            "dpsi_x".into(),
            "dpsi_y".into(),
            "dpsi_z".into(),
            "psi_stale".into(),
        ]);
        h.join(",")
    }

    fn write_row(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        write!(w, "{}", self.t)?;
        for v in self
            .terms
            .head
            .iter()
            .chain(&self.terms.feedforward)
            .chain(&self.terms.waist)
            .chain(&self.terms.gait)
            .chain(&self.terms.delta_psi)
        {
            write!(w, ",{v}")?;
        }
        write!(w, ",{}", u8::from(self.psi_stale))
    }
}
