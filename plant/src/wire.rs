//! The plant's side of the wire contract: what its sensors give as a
//! [`common::msg::PlantState`], and the per-period log record. The plant process and the
//! in-process runner share these.

use common::msg::PlantState;
use common::N_JOINTS;

use common::ContactPhase;
use sim::Plant;

common::wire_message! {
    /// One period of the plant's log: the state after a period and the torque applied in the
    /// next one, with the contact forces (in `run.mcap` as the state and its [`SimRecord`];
    /// exported as `log.csv`). The simulator's view, truth included: evaluation only.
    #[wire_name(PlantLog)]
    pub struct LogRecord {
        /// Simulation time, s.
        pub t: f64,
        /// Base x, z of joint 1's origin, world, m.
        pub base: [f64; 2],
        /// q1..q17, rad.
        pub q: [f64; 17],
        /// q̇1..q̇17, rad/s.
        pub qd: [f64; 17],
        /// Torque applied in the period that starts at this state, N·m (after clamping).
        pub tau: [f64; 17],
        /// Head reference point, world, m.
        pub head: [f64; 3],
        /// Normal contact forces [right heel, right toe, left heel, left toe], N.
        pub normal: [f64; 4],
        /// Friction forces, same order, N.
        pub friction: [f64; 4],
        /// Sliding speed of each foot [right, left], m/s.
        pub slide: [f64; 2],
        /// Lowest sole height of each foot [right, left], m.
        pub lowest: [f64; 2],
        /// Support switches so far.
        pub switches: u32,
        /// 0 right foot supports, 1 left.
        pub support: u8,
        /// 1 if the plant applied its fallback instead of a controller's torque.
        pub fallback: u8,
        /// Contact phase codes of the feet [right, left].
        pub phase: [u8; 2],
    }
}

const _: () = assert!(core::mem::size_of::<LogRecord>() == 560);

common::wire_message! {
    /// What only the simulator knows of one period, the part of its [`LogRecord`] that the
    /// state it published ([`PlantState`], logged beside it) does not already hold: the
    /// `/plant/sim` channel of `run.mcap`. With the state of the same `seq` it makes the
    /// period's [`LogRecord`] again ([`LogRecord::join`]).
    #[wire_name(PlantSim)]
    pub struct SimRecord {
        /// `PlantState::seq` of the state this period starts at.
        pub seq: u64,
        /// Base x, z of joint 1's origin, world, m.
        pub base: [f64; 2],
        /// Torque applied in the period that starts at this state, N·m (after clamping).
        pub tau: [f64; 17],
        /// Head reference point, world, m.
        pub head: [f64; 3],
        /// Normal contact forces [right heel, right toe, left heel, left toe], N.
        pub normal: [f64; 4],
        /// Friction forces, same order, N.
        pub friction: [f64; 4],
        /// Sliding speed of each foot [right, left], m/s.
        pub slide: [f64; 2],
        /// Lowest sole height of each foot [right, left], m.
        pub lowest: [f64; 2],
        /// 1 if the plant applied its fallback instead of a controller's torque.
        pub fallback: u8,
        /// Zero.
        pub _reserved: [u8; 7],
    }
}

const _: () = assert!(core::mem::size_of::<SimRecord>() == 288);

impl SimRecord {
    /// The simulator's part of `plant`'s current state, state `seq`, with the torque about to
    /// be applied.
    pub fn capture(plant: &Plant, seq: u64, tau: &[f64; N_JOINTS], fallback: bool) -> Self {
        let r = LogRecord::capture(plant, tau, fallback);
        Self {
            seq,
            base: r.base,
            tau: r.tau,
            head: r.head,
            normal: r.normal,
            friction: r.friction,
            slide: r.slide,
            lowest: r.lowest,
            fallback: r.fallback,
            _reserved: [0; 7],
        }
    }
}

impl LogRecord {
    /// The record of a period from the state the plant published at its start and the
    /// simulator's part ([`SimRecord`] of the same `seq`): what [`LogRecord::capture`] gave
    /// then, bit for bit.
    pub fn join(state: &PlantState, sim: &SimRecord) -> Self {
        Self {
            t: state.t_sim,
            base: sim.base,
            q: state.q,
            qd: state.qd,
            tau: sim.tau,
            head: sim.head,
            normal: sim.normal,
            friction: sim.friction,
            slide: sim.slide,
            lowest: sim.lowest,
            switches: state.steps,
            support: state.support,
            fallback: sim.fallback,
            phase: state.contact_phase,
        }
    }

    /// The record of `plant`'s current state with the torque about to be applied.
    pub fn capture(plant: &Plant, tau: &[f64; N_JOINTS], fallback: bool) -> Self {
        let s = &plant.state;
        let (head, _) = plant.head_pose();
        let (applied, _) = plant.clamp_torque(tau);
        let c = &s.contact;
        Self {
            t: s.t,
            base: [s.q[0], s.q[1]],
            q: s.joints(),
            qd: s.joint_rates(),
            tau: applied,
            head: [head.x, head.y, head.z],
            normal: [
                c[0].normal[0],
                c[0].normal[1],
                c[1].normal[0],
                c[1].normal[1],
            ],
            friction: [
                c[0].friction[0],
                c[0].friction[1],
                c[1].friction[0],
                c[1].friction[1],
            ],
            slide: [c[0].slide_speed, c[1].slide_speed],
            lowest: [c[0].lowest, c[1].lowest],
            switches: s.switches,
            support: s.support.index() as u8,
            fallback: u8::from(fallback),
            phase: [c[0].phase as u8, c[1].phase as u8],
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
        for f in 0..2 {
            let phase = ContactPhase::try_from(self.phase[f]).map_or("?", |p| p.name());
            write!(
                w,
                ",{phase},{},{},{},{},{},{}",
                self.normal[2 * f],
                self.normal[2 * f + 1],
                self.friction[2 * f],
                self.friction[2 * f + 1],
                self.slide[f],
                self.lowest[f]
            )?;
        }
        write!(w, ",{}", self.fallback)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::PlantConfig;

    #[test]
    fn a_state_and_its_sim_record_join_into_the_log_record_bit_for_bit() {
        let humanoid = model::Humanoid::default_model().expect("model");
        let mut plant = Plant::new(humanoid, PlantConfig::default()).expect("plant");
        let mut tau = [0.0; N_JOINTS];
        for k in 0..300u64 {
            // Torques that move every joint, some beyond their limits (clamped).
            for (j, t) in tau.iter_mut().enumerate().skip(1) {
                *t = 400.0 * ((k as f64) * 0.01 + j as f64).sin();
            }
            let state = plant.state_message(7, k);
            let sim = SimRecord::capture(&plant, k, &tau, k % 2 == 0);
            let joined = LogRecord::join(&state, &sim);
            let direct = LogRecord::capture(&plant, &tau, k % 2 == 0);
            assert_eq!(
                common::contract::as_bytes(&joined),
                common::contract::as_bytes(&direct),
                "period {k}"
            );
            if plant.step(&tau).is_err() || plant.state.fall.is_some() {
                break;
            }
        }
        assert!(
            plant.state.t > 0.05,
            "the plant moved: t = {}",
            plant.state.t
        );
    }
}
