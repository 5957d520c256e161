//! Bad bytes on the torque input are never integrated: 10⁵ random payloads and 10⁵ bit-flipped
//! valid ones (proptest), each taken as a `TorqueCmd` straight from its bytes as the plant
//! takes it from shared memory. What `TorqueCmd::validate` accepts is finite with τ1 = 0; what
//! the plant then applies is within every joint's effort limit, and a step with it leaves the
//! state finite (or stops with an error, never with NaN).

use common::msg::TorqueCmd;
use model::Humanoid;
use proptest::prelude::*;
use sim::{Plant, PlantConfig};

const SIZE: usize = core::mem::size_of::<TorqueCmd>();

/// The command whose bytes are `bytes`: every bit pattern is a valid `TorqueCmd` (integers
/// and floats only), as a peer in shared memory may write it.
fn from_bytes(bytes: &[u8; SIZE]) -> TorqueCmd {
    let mut cmd = TorqueCmd::default();
    // SAFETY: TorqueCmd is #[repr(C)] of integers and floats without padding (asserted in
    // common::msg), so any SIZE bytes are a valid value of it.
    unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut cmd as *mut TorqueCmd).cast(), SIZE)
    };
    cmd
}

fn to_bytes(cmd: &TorqueCmd) -> [u8; SIZE] {
    let mut b = [0u8; SIZE];
    // SAFETY: as above, reading the value's bytes.
    unsafe {
        core::ptr::copy_nonoverlapping((cmd as *const TorqueCmd).cast(), b.as_mut_ptr(), SIZE)
    };
    b
}

struct Rig {
    plant: Plant,
    accepted: u64,
    rejected: u64,
}

impl Rig {
    fn new() -> Self {
        let plant = Plant::new(
            Humanoid::default_model().expect("model"),
            PlantConfig::default(),
        )
        .expect("plant");
        Self {
            plant,
            accepted: 0,
            rejected: 0,
        }
    }

    /// What the plant does with one received command.
    fn take(&mut self, cmd: &TorqueCmd) -> Result<(), TestCaseError> {
        if cmd.validate().is_err() {
            self.rejected += 1;
            return Ok(());
        }
        self.accepted += 1;
        prop_assert!(cmd.tau.iter().all(|v| v.is_finite()));
        prop_assert_eq!(cmd.tau[0], 0.0);
        let (applied, _) = self.plant.clamp_torque(&cmd.tau);
        let model = self.plant.humanoid().floating(self.plant.state.support);
        for (k, a) in applied.iter().enumerate().skip(1) {
            prop_assert!(a.abs() <= model.joints[k + 2].effort);
        }
        match self.plant.step(&cmd.tau) {
            Ok(_) => {
                let s = &self.plant.state;
                prop_assert!(s.q.iter().chain(&s.qd).all(|v| v.is_finite()));
                if s.fall.is_some() {
                    *self = Rig {
                        accepted: self.accepted,
                        rejected: self.rejected,
                        ..Rig::new()
                    };
                }
            }
            // A diverging step stops the run with an error (the plant process reports it).
            Err(_) => {
                *self = Rig {
                    accepted: self.accepted,
                    rejected: self.rejected,
                    ..Rig::new()
                }
            }
        }
        Ok(())
    }
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

#[test]
fn random_payloads_are_never_integrated_out_of_contract() {
    let rig = std::cell::RefCell::new(Rig::new());
    let mut runner = proptest::test_runner::TestRunner::new(config(100_000));
    runner
        .run(&proptest::array::uniform32(any::<[u8; 6]>()), |chunks| {
            let mut bytes = [0u8; SIZE];
            for (dst, src) in bytes.chunks_mut(6).zip(chunks.iter()) {
                dst.copy_from_slice(&src[..dst.len()]);
            }
            rig.borrow_mut().take(&from_bytes(&bytes))
        })
        .expect("a random payload was integrated out of contract");
    // Random bits almost never give τ1 = 0 exactly: nearly all are rejected.
    let rig = rig.into_inner();
    assert!(rig.rejected > 99_000, "{} rejected", rig.rejected);
}

#[test]
fn bit_flipped_commands_are_never_integrated_out_of_contract() {
    let rig = std::cell::RefCell::new(Rig::new());
    let mut good = TorqueCmd::default();
    for (k, t) in good.tau.iter_mut().enumerate().skip(1) {
        *t = 5.0 * ((k as f64) * 0.7).sin();
    }
    let base = to_bytes(&good);
    let mut runner = proptest::test_runner::TestRunner::new(config(100_000));
    runner
        .run(&proptest::collection::vec(0..SIZE * 8, 1..8), |bits| {
            let mut bytes = base;
            for b in bits {
                bytes[b / 8] ^= 1 << (b % 8);
            }
            rig.borrow_mut().take(&from_bytes(&bytes))
        })
        .expect("a bit-flipped payload was integrated out of contract");
    // Both outcomes occur: flips outside τ and the exponent are accepted, others rejected.
    let rig = rig.into_inner();
    assert!(
        rig.accepted > 1000 && rig.rejected > 1000,
        "{} / {}",
        rig.accepted,
        rig.rejected
    );
}
