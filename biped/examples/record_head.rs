//! Record the head trajectory of a real walk (the in-process runner, true ψ) for the vision
//! benchmark: `cargo run --release -p biped --example record_head -- [seconds] [out.csv]`.
//!
//! Writes one row per 10 ms (100 Hz): `t,x,y,z,qw,qx,qy,qz`, the head pose in the world
//! (m; unit quaternion), from the `walk` preset at D = 25. The file committed as
//! `vision/benches/data/head_walk_d25.csv` was made with the defaults (10 s).

use std::io::Write;

use anyhow::{Context, Result};
use biped::{RunConfig, Runner};

fn main() -> Result<()> {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let out = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "vision/benches/data/head_walk_d25.csv".into());
    let mut cfg = RunConfig::load("walk")?;
    cfg.controller.vla.d = 25.0;
    cfg.run.max_time = secs;
    let mut r = Runner::new(&cfg)?;
    r.record_head = true;
    let o = r.run(None, |_, _| {})?;
    anyhow::ensure!(o.fall.is_none(), "the walk fell: {:?}", o.fall);
    let every = (0.01 / cfg.plant.dt).round().max(1.0) as usize;
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&out).with_context(|| format!("cannot create {out}"))?,
    );
    writeln!(f, "t,x,y,z,qw,qx,qy,qz")?;
    for (t, h) in o.head_track.iter().step_by(every) {
        let q = h.rotation.quaternion();
        writeln!(
            f,
            "{t:.4},{:.6},{:.6},{:.6},{:.8},{:.8},{:.8},{:.8}",
            h.translation.x, h.translation.y, h.translation.z, q.w, q.i, q.j, q.k
        )?;
    }
    f.flush()?;
    println!("{} rows -> {out}", o.head_track.len().div_ceil(every));
    Ok(())
}
