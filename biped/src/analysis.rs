//! A run's outcome read back from its `run.mcap` (the plant's per-period records, `/plant/sim`
//! joined with `/plant/state`): what the launcher reports for the three-process runs (the
//! in-process runner records the same things while it runs); and the CSV export of the logs
//! (`biped export`).

use std::path::Path;

use anyhow::{Context, Result};
use common::csvlog::write_csv;
use common::Side;
use logbook::Recording;
use model::{forward_kinematics, Data, Humanoid};
use nalgebra::Isometry3;
use plant::record::topic;
use plant::wire::LogRecord;

use crate::runner::{box_poses, link_orders, segments, Frame, Outcome};

/// The plant's per-period records in `run.mcap`, in order ([`plant::record::log_records`]).
pub fn log_records(path: &Path) -> Result<Vec<LogRecord>> {
    Ok(plant::record::log_records(&Recording::read(path)?))
}

/// An [`Outcome`] from the plant's records of `run.mcap` (steps, switches, step lengths, the
/// waist and shoulder series, stick-figure frames at `frame_rate` per second). Wall time, fall
/// and error are not in the records: the caller fills them from the plant's `summary.json`.
/// With `psi_target` (Σ_R in the world, [`common::Scene::target_pose`]), ψ from the camera is
/// also compared with the truth ([`psi_errors`]) into `Outcome::psi_errors`.
pub fn outcome_from_log(
    path: &Path,
    humanoid: &Humanoid,
    frame_rate: f64,
    psi_target: Option<&Isometry3<f64>>,
) -> Result<Outcome> {
    let rec = Recording::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let records = plant::record::log_records(&rec);
    let mut o = outcome_from_records(&records, humanoid, frame_rate)?;
    if let Some(target) = psi_target {
        o.psi_errors = Some(psi_errors(&rec, target));
    }
    Ok(o)
}

/// ψ's errors against the truth, from the evaluation side of a plant's recording: every ψ the
/// plant logged (as the estimator published it) against the true head pose logged at the state
/// it was captured at, in Σ_R (`target` is Σ_R's pose in the world). Neither the estimator nor
/// the controller sees this: it is computed after the run from the log. `frames_lost` stays 0
/// (the caller knows how many frames were captured).
pub fn psi_errors(rec: &Recording, target: &Isometry3<f64>) -> vision::PsiErrorStats {
    let target_inv = target.inverse();
    let truth: std::collections::HashMap<(u64, u64), Isometry3<f64>> = rec
        .messages::<plant::eval::Truth>(topic::NAMES[topic::TRUTH])
        .map(|t| ((t.run_id, t.seq), target_inv * t.head()))
        .collect();
    let mut stats = vision::PsiErrorStats::default();
    for psi in rec.messages::<common::msg::HeadPose>(topic::NAMES[topic::PSI]) {
        if let Some(t) = truth.get(&(psi.run_id, psi.state_seq)) {
            stats.add(&psi, t);
        }
    }
    stats.finish();
    stats
}

/// An [`Outcome`] from the plant's per-period records.
pub fn outcome_from_records(
    records: &[LogRecord],
    humanoid: &Humanoid,
    frame_rate: f64,
) -> Result<Outcome> {
    let orders = link_orders(humanoid);
    let mut data = [
        Data::new(humanoid.floating(Side::Right)),
        Data::new(humanoid.floating(Side::Left)),
    ];
    let mut o = Outcome::empty();
    let (mut last_sw, mut last_x, mut next_frame) = (0u32, f64::NAN, 0.0);
    for (n, r) in records.iter().enumerate() {
        let (t, sw, x) = (r.t, r.switches, r.base[0]);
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
        for (s, j) in [
            (&mut o.waist, 7usize),
            (&mut o.shoulder_right, 10),
            (&mut o.shoulder_left, 13),
        ] {
            s.t.push(t);
            s.q.push(r.q[j]);
            s.qd.push(r.qd[j]);
        }
        if n == 0 {
            o.head_start = r.head[2];
        }
        o.head_min = o.head_min.min(r.head[2]);
        for low in r.lowest {
            o.max_penetration = o.max_penetration.max(-low);
        }
        if t >= next_frame {
            next_frame += 1.0 / frame_rate;
            let side = Side::from_index(usize::from(r.support)).unwrap_or(Side::Right);
            let m = humanoid.floating(side);
            let mut full = vec![x, r.base[1]];
            full.extend_from_slice(&r.q);
            let k = side.index();
            forward_kinematics(m, &mut data[k], &full)?;
            o.frames.push(Frame {
                t,
                segments: segments(m, &data[k], &orders[k]),
                boxes: box_poses(m, &data[k], &orders[k]),
                support: side,
            });
        }
        o.sim_time = t;
    }
    Ok(o)
}

/// Writes the CSV export of the log `mcap` into `dir`: from a `run.mcap`, `log.csv` (one row
/// per period record, the format of [`LogRecord`]'s CSV) and `psi.csv` (one row per ψ);
/// from a `controller.mcap`, `controller.csv`. Returns the files written.
pub fn export_csv(mcap: &Path, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let rec = Recording::read(mcap)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut written = vec![];
    let mut out = |name: &str, rows: usize, res: std::io::Result<()>| -> Result<()> {
        let path = dir.join(name);
        res.with_context(|| format!("cannot write {}", path.display()))?;
        if rows > 0 {
            written.push(path);
        }
        Ok(())
    };
    let log = plant::record::log_records(&rec);
    if !log.is_empty() {
        out("log.csv", log.len(), write_csv(&dir.join("log.csv"), &log))?;
    }
    let psi: Vec<vision::PsiRecord> = rec
        .messages::<common::msg::HeadPose>(topic::NAMES[topic::PSI])
        .map(vision::PsiRecord)
        .collect();
    if !psi.is_empty() {
        out("psi.csv", psi.len(), write_csv(&dir.join("psi.csv"), &psi))?;
    }
    let terms: Vec<common::terms::TermsRecord> = rec.messages(controller::log::TERMS).collect();
    if !terms.is_empty() {
        out(
            "controller.csv",
            terms.len(),
            write_csv(&dir.join("controller.csv"), &terms),
        )?;
    }
    Ok(written)
}
