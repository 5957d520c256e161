//! The controller's per-period log record: the law's terms for each state answered, in
//! `controller.mcap` and exported as `controller.csv`. The controller process and the
//! in-process runner write it (the `laws` crate fills it from a law's terms); `biped export`
//! and the reports read it back.

use crate::N_JOINTS;

crate::wire_message! {
    /// The law's terms for one state: the `/controller/terms` channel of `controller.mcap`
    /// (exported as `controller.csv`).
    #[wire_name(ControllerTerms)]
    pub struct TermsRecord {
        /// Simulation time of the state answered, s.
        pub t: f64,
        /// τh, N·m.
        pub head: [f64; 17],
        /// τt, N·m.
        pub feedforward: [f64; 17],
        /// τw, N·m.
        pub waist: [f64; 17],
        /// τg, the gait terms, N·m.
        pub gait: [f64; 17],
        /// δψ, position part in the head frame, m.
        pub delta_psi: [f64; 3],
        /// 1 if ψ was missing or invalid and the last valid one was used.
        pub psi_stale: u8,
        /// Always zero; keeps the layout free of implicit padding.
        pub _reserved: [u8; 7],
    }
}

impl crate::csvlog::CsvRecord for TermsRecord {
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
            .head
            .iter()
            .chain(&self.feedforward)
            .chain(&self.waist)
            .chain(&self.gait)
            .chain(&self.delta_psi)
        {
            write!(w, ",{v}")?;
        }
        write!(w, ",{}", self.psi_stale)
    }
}
