//! Bad bytes on the controller's state input are never used: 10⁵ random payloads and 10⁵
//! bit-flipped real states (proptest), taken as a `PlantState` straight from their bytes as
//! the controller takes it from shared memory. A state gives an observation only if every
//! value the law reads is finite and every code valid; the law, fed it, answers with τ1 = 0.

use common::msg::PlantState;
use laws::wire::observation;
use laws::{ControlLaw, Vla, VlaConfig};
use proptest::prelude::*;

const SIZE: usize = core::mem::size_of::<PlantState>();

fn from_bytes(bytes: &[u8]) -> PlantState {
    let mut s = PlantState::default();
    // SAFETY: PlantState is #[repr(C)] of integers and floats without padding (asserted in
    // common::msg): any SIZE bytes are a valid value of it.
    unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut s as *mut PlantState).cast(), SIZE)
    };
    s
}

fn to_bytes(s: &PlantState) -> Vec<u8> {
    let mut b = vec![0u8; SIZE];
    // SAFETY: as above, reading the value's bytes.
    unsafe {
        core::ptr::copy_nonoverlapping((s as *const PlantState).cast(), b.as_mut_ptr(), SIZE)
    };
    b
}

fn check(state: &PlantState, law: &mut Vla, used: &mut u64) -> Result<(), TestCaseError> {
    let Ok(obs) = observation(state, None) else {
        return Ok(());
    };
    *used += 1;
    prop_assert!(obs.t.is_finite() && obs.t_switch.is_finite());
    prop_assert!(obs.q.iter().chain(&obs.qd).all(|v| v.is_finite()));
    prop_assert!(state.dt > 0.0 && state.support < 2 && state.contact_phase.iter().all(|&c| c < 5));
    let tau = law.torque(&obs);
    prop_assert_eq!(tau[0], 0.0);
    Ok(())
}

fn law() -> Vla {
    let cfg = VlaConfig {
        head: false,
        ..VlaConfig::default()
    };
    Vla::new(
        model::Humanoid::default_model().expect("model"),
        cfg,
        &common::Scene::default(),
    )
    .expect("law")
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 100_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

#[test]
fn random_states_are_used_only_when_in_contract() {
    let rig = std::cell::RefCell::new((law(), 0u64));
    proptest::test_runner::TestRunner::new(config())
        .run(&proptest::collection::vec(any::<u8>(), SIZE), |bytes| {
            let (l, n) = &mut *rig.borrow_mut();
            check(&from_bytes(&bytes), l, n)
        })
        .expect("an out-of-contract state was used");
}

#[test]
fn bit_flipped_states_are_used_only_when_in_contract() {
    let mut good = PlantState {
        dt: 1e-3,
        t_sim: 2.0,
        t_switch: 1.7,
        contact_phase: [1, 0],
        ..PlantState::default()
    };
    good.q[1] = -0.1;
    good.q[2] = 0.2;
    let base = to_bytes(&good);
    let rig = std::cell::RefCell::new((law(), 0u64));
    proptest::test_runner::TestRunner::new(config())
        .run(&proptest::collection::vec(0..SIZE * 8, 1..6), |bits| {
            let mut bytes = base.clone();
            for b in bits {
                bytes[b / 8] ^= 1 << (b % 8);
            }
            let (l, n) = &mut *rig.borrow_mut();
            check(&from_bytes(&bytes), l, n)
        })
        .expect("an out-of-contract state was used");
    // Flips outside the checked fields (sequence numbers, stamps, flags) keep a usable state.
    assert!(rig.borrow().1 > 10_000, "{} used", rig.borrow().1);
}
