//! A controller of your own: a law that keeps the robot standing, served on a domain by the
//! controller host, which fills the wire contract, follows the plant's runs and says goodbye.
//!
//! `cargo run --release --manifest-path examples/rust-controller/Cargo.toml -- --domain D`
use common::N_JOINTS;
use laws::{Balance, ControlLaw, Observation};

/// Stands on the balance law, with the arms held still.
struct Stand(Balance);

impl ControlLaw for Stand {
    fn torque(&mut self, obs: &Observation) -> [f64; N_JOINTS] {
        let mut tau = self.0.torque(obs);
        for j in [10, 13] {
            tau[j] -= 2.0 * obs.qd[j];
        }
        tau
    }
}

fn main() -> std::process::ExitCode {
    controller::node::main("stand (example)", |h| {
        Box::new(Stand(Balance::with_defaults(h.clone())))
    })
}
