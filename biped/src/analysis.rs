//! A run's outcome read back from the plant's `log.csv`: what the launcher reports for the
//! three-process runs (the in-process runner records the same things while it runs).

use std::collections::HashMap;
use std::path::Path;

use anyhow::{bail, Context, Result};
use common::{Side, N_JOINTS};
use plant::{forward_kinematics, Data, Humanoid};

use crate::runner::{link_orders, segments, Frame, Outcome, Series};

/// Parse `log.csv` into an [`Outcome`] (steps, switches, step lengths, the waist and shoulder
/// series, stick-figure frames at `frame_rate` per second). Wall time, fall and error are not
/// in the log: the caller fills them from the plant's `summary.json`.
pub fn outcome_from_log(path: &Path, humanoid: &Humanoid, frame_rate: f64) -> Result<Outcome> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty log")?.split(',').collect();
    let col: HashMap<&str, usize> = header.iter().enumerate().map(|(i, h)| (*h, i)).collect();
    let need = |name: &str| {
        col.get(name)
            .copied()
            .with_context(|| format!("{} has no column `{name}`", path.display()))
    };
    let (ct, cs, cw, cx, cz) = (
        need("t")?,
        need("support")?,
        need("switches")?,
        need("base_x")?,
        need("base_z")?,
    );
    let cq: Vec<usize> = (1..=N_JOINTS)
        .map(|i| need(&format!("q{i}")))
        .collect::<Result<_>>()?;
    let cqd: Vec<usize> = (1..=N_JOINTS)
        .map(|i| need(&format!("qd{i}")))
        .collect::<Result<_>>()?;
    let orders = link_orders(humanoid);
    let mut data = [
        Data::new(humanoid.floating(Side::Right)),
        Data::new(humanoid.floating(Side::Left)),
    ];
    let mut o = Outcome {
        steps: 0,
        switches: 0,
        step_lengths: vec![],
        switch_times: vec![],
        fall: None,
        error: None,
        sim_time: 0.0,
        wall_time: 0.0,
        waist: Series::default(),
        shoulder_right: Series::default(),
        shoulder_left: Series::default(),
        frames: vec![],
        clamped: 0,
        max_penetration: 0.0,
        head_start: 0.0,
        head_min: f64::INFINITY,
        psi_errors: None,
        psi_use: None,
        head_track: vec![],
    };
    let (mut last_sw, mut last_x, mut next_frame) = (0u32, f64::NAN, 0.0);
    let clow = [
        col.get("right_lowest").copied(),
        col.get("left_lowest").copied(),
    ];
    let chead = col.get("head_z").copied();
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            bail!(
                "{} line {}: {} fields, the header has {}",
                path.display(),
                n + 2,
                f.len(),
                header.len()
            );
        }
        let num = |i: usize| {
            f[i].parse::<f64>().with_context(|| {
                format!(
                    "{} line {}: `{}` is not a number",
                    path.display(),
                    n + 2,
                    f[i]
                )
            })
        };
        let t = num(ct)?;
        let sw = num(cw)? as u32;
        let x = num(cx)?;
        if sw > last_sw && last_x.is_finite() {
            // The switch happened during the previous period: the pivot moved to the new foot.
            let len = x - last_x;
            o.switches += 1;
            o.step_lengths.push(len);
            o.switch_times.push(t);
            if len > 0.0 {
                o.steps += 1;
            }
        }
        last_sw = sw;
        last_x = x;
        let q: Vec<f64> = cq.iter().map(|&i| num(i)).collect::<Result<_>>()?;
        let qd: Vec<f64> = cqd.iter().map(|&i| num(i)).collect::<Result<_>>()?;
        for (s, j) in [
            (&mut o.waist, 7usize),
            (&mut o.shoulder_right, 10),
            (&mut o.shoulder_left, 13),
        ] {
            s.t.push(t);
            s.q.push(q[j]);
            s.qd.push(qd[j]);
        }
        if let Some(c) = chead {
            let z = num(c)?;
            if n == 0 {
                o.head_start = z;
            }
            o.head_min = o.head_min.min(z);
        }
        for c in clow.iter().flatten() {
            o.max_penetration = o.max_penetration.max(-num(*c)?);
        }
        if t >= next_frame {
            next_frame += 1.0 / frame_rate;
            let side = if f[cs] == "left" {
                Side::Left
            } else {
                Side::Right
            };
            let m = humanoid.floating(side);
            let mut full = vec![x, num(cz)?];
            full.extend_from_slice(&q);
            let k = plant::sim::side_index(side);
            forward_kinematics(m, &mut data[k], &full)?;
            o.frames.push(Frame {
                t,
                segments: segments(m, &data[k], &orders[k]),
                support: side,
            });
        }
        o.sim_time = t;
    }
    Ok(o)
}
