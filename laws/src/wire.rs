//! The controller's side of the wire contract: an [`Observation`] from a
//! [`common::msg::PlantState`] and the newest ψ, and the per-period log record of the law's
//! terms ([`terms_record`], a [`TermsRecord`]). The controller process and the in-process
//! runner share these.

use common::msg::{HeadPose, PlantState, StateError};
use common::terms::TermsRecord;

use crate::{Observation, Psi, Telemetry};

/// ψ as the controller uses it (target in the head frame, H_T_R) from a message carrying the
/// head's pose in the target frame (R_T_H); `None` if the message is marked invalid or out of
/// contract (a non-finite value, or an orientation far from a unit quaternion).
pub fn psi_of(msg: &HeadPose) -> Option<Psi> {
    if msg.valid == 0 || !psi_in_contract(msg) {
        return None;
    }
    Some(Psi::from_isometry(&msg.pose().inverse()))
}

/// Whether a ψ message's pose is usable: finite, its quaternion of norm 1 within 1e-3.
pub fn psi_in_contract(msg: &HeadPose) -> bool {
    let finite = msg
        .position
        .iter()
        .chain(&msg.orientation)
        .all(|v| v.is_finite());
    let norm2: f64 = msg.orientation.iter().map(|v| v * v).sum();
    finite && (norm2 - 1.0).abs() < 2e-3
}

/// What the controller sees: the state message and the ψ to use (or none). A state that
/// fails [`PlantState::validate`] (non-finite values, bad codes) gives no observation.
pub fn observation(state: &PlantState, psi: Option<&HeadPose>) -> Result<Observation, StateError> {
    state.validate()?;
    let code = |code| StateError::Code {
        seq: state.seq,
        code,
    };
    let support = state.support_side().map_err(code)?;
    let phases = state.contact_phases().map_err(code)?;
    let free = phases[support.other().index()];
    Ok(Observation {
        t: state.t_sim,
        t_switch: state.t_switch,
        support,
        switches: state.steps,
        q: state.q,
        qd: state.qd,
        free_foot: free,
        support_foot: phases[support.index()],
        psi: psi.and_then(psi_of),
        psi_captured: psi.map_or(f64::NAN, |p| p.t_sim_capture),
    })
}

/// The record of the terms a law told (`telemetry`) for the state at `t`; `None` when the law
/// tells no terms (nothing to log).
pub fn terms_record(t: f64, telemetry: &Telemetry, psi_stale: bool) -> Option<TermsRecord> {
    telemetry.terms.map(|terms| TermsRecord {
        t,
        head: terms.head,
        feedforward: terms.feedforward,
        waist: terms.waist,
        gait: terms.gait,
        delta_psi: terms.delta_psi,
        psi_stale: u8::from(psi_stale),
        _reserved: [0; 7],
    })
}
