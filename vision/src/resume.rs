//! The estimator's last pose, saved so that a vision process started again mid-run resumes
//! from it, as a localiser saves its last pose for its next start.
//!
//! Without a prior, a [`crate::Tracker`] starts its search at `estimator.start_head`, the run's
//! starting place. The course repeats its colour codes every three stations (4.5 m with the
//! default 1.5 m spacing), so the view from a head one period further on is the view from the
//! start: a tracker started there from scratch can lock onto a pose a period behind the true
//! one, and one started farther away finds nothing near its prior and never re-acquires. So
//! the vision process saves its own last valid ψ (never the truth) with the plant run's id and
//! the capture time, at most every [`SAVE_EVERY`] s of simulated time, and a vision process
//! that starts on a run with a saved pose starts its search there
//! ([`crate::Tracker::start_from`]). A pose of another run is ignored, and the run's last frame
//! removes the file.
//!
//! The file is small JSON, written to a temporary file and renamed over the old one, so a
//! process killed while writing leaves the previous pose whole. By default it lives in the
//! system's temporary directory, one per domain ([`PoseFile::for_domain`]). The vision
//! process writes it from a thread of its own ([`PoseSaver`]): on this project's machine a
//! write and rename took 0.6 ms at the median and up to 8.6 ms, too long for a loop with a
//! 5 ms frame period.

use std::path::{Path, PathBuf};

use common::msg::HeadPose;
use ipc::service::Domain;
use serde::{Deserialize, Serialize};

/// Simulated time between two saves of the pose, s (10 Hz: the head moves about 3 cm
/// meanwhile at walking speed, well inside the tracker's re-acquisition reach).
pub const SAVE_EVERY: f64 = 0.1;

/// A saved ψ: the head's pose in Σ_R when `t_sim` s of run `run_id` had passed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SavedPose {
    /// `PlantState::run_id` of the run.
    pub run_id: u64,
    /// Capture time of the ψ, s since the plant's start.
    pub t_sim: f64,
    /// Head position in Σ_R, m.
    pub position: [f64; 3],
    /// Head orientation in Σ_R, unit quaternion `[w, x, y, z]`.
    pub orientation: [f64; 4],
}

impl SavedPose {
    /// The pose of `psi` (its run, capture time, position and orientation).
    pub fn of(psi: &HeadPose) -> Self {
        Self {
            run_id: psi.run_id,
            t_sim: psi.t_sim_capture,
            position: psi.position,
            orientation: psi.orientation,
        }
    }

    /// ψ as a message would carry it (position, orientation and capture time; the rest zero).
    pub fn as_head_pose(&self) -> HeadPose {
        HeadPose {
            run_id: self.run_id,
            t_sim_capture: self.t_sim,
            position: self.position,
            orientation: self.orientation,
            ..HeadPose::default()
        }
    }
}

/// Where the pose is saved.
#[derive(Debug, Clone)]
pub struct PoseFile {
    path: PathBuf,
}

impl PoseFile {
    /// The pose file at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    /// The default for `domain`: `biped-{domain}-vision-pose.json` in the temporary
    /// directory (`$TMPDIR`, else `/tmp`).
    pub fn for_domain(domain: &Domain) -> Self {
        Self::new(std::env::temp_dir().join(format!("biped-{}-vision-pose.json", domain.as_str())))
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The pose saved for run `run_id`, if there is one. No file, or one of another run:
    /// `Ok(None)`; a file that cannot be read or parsed, or holds a non-finite pose: an error
    /// naming the file and the problem (the caller starts from scratch).
    pub fn load(&self, run_id: u64) -> Result<Option<SavedPose>, String> {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("cannot read {}: {e}", self.path.display())),
        };
        let p: SavedPose = serde_json::from_str(&text)
            .map_err(|e| format!("{} is not a saved pose: {e}", self.path.display()))?;
        let finite = p.t_sim.is_finite()
            && p.position
                .iter()
                .chain(&p.orientation)
                .all(|v| v.is_finite());
        let norm = p.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        // ψ's quaternion is unit to about 1e-12 (renormalised); a file rounded by hand may be
        // a little off, but a pose far from unit is no ψ.
        if !finite || (norm - 1.0).abs() > 1e-3 {
            return Err(format!(
                "{} holds no valid pose (position {:?}, orientation {:?}, t_sim {})",
                self.path.display(),
                p.position,
                p.orientation,
                p.t_sim
            ));
        }
        Ok((p.run_id == run_id).then_some(p))
    }

    /// Write `pose` over the file's last (which ones and how often is [`PoseSaver`]'s).
    pub fn save(&self, pose: &SavedPose) -> std::io::Result<()> {
        let mut tmp = self.path.clone().into_os_string();
        tmp.push(".tmp");
        std::fs::write(&tmp, serde_json::to_string(pose)? + "\n")?;
        std::fs::rename(&tmp, &self.path)
    }

    /// Remove the file (the run is over). No file is no error.
    pub fn remove(&self) -> std::io::Result<()> {
        match std::fs::remove_file(&self.path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        }
    }
}

/// What the saver thread is asked to do.
enum Job {
    Save(SavedPose),
    Remove,
}

/// A [`PoseFile`] written from a thread of its own, so that a slow disk never holds up the
/// loop. [`PoseSaver::offer`] hands a ψ over without waiting (one at a time: a ψ offered while
/// the last is still being written is left out, the next one a tenth of a second on will do);
/// a failure is said once per streak of failures, on the thread's standard error.
pub struct PoseSaver {
    tx: Option<std::sync::mpsc::SyncSender<Job>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The run and capture time of the last ψ handed over, s.
    offered_at: Option<(u64, f64)>,
}

impl PoseSaver {
    /// Starts the thread that writes `file`. `who` prefixes its messages (`vision`).
    pub fn new(file: PoseFile, who: &'static str) -> std::io::Result<Self> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Job>(1);
        let thread = std::thread::Builder::new()
            .name("pose-saver".into())
            .spawn(move || {
                // SCHED_IDLE: woken by the loop's hand-over, the writer must not take the core
                // from it (on CFS a woken thread preempts; under SCHED_FIFO it would inherit the
                // loop's priority). It writes when a core is free; while it is busy, offers
                // are left out.
                let idle = libc::sched_param { sched_priority: 0 };
                // SAFETY: sched_setscheduler on the calling thread (0) with a valid parameter.
                let _ = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &idle) };
                let mut failing = false;
                for job in rx {
                    let done = match job {
                        Job::Save(pose) => file.save(&pose),
                        Job::Remove => file.remove(),
                    };
                    match done {
                        Ok(()) => failing = false,
                        Err(e) if !failing => {
                            failing = true;
                            eprintln!(
                                "{who}: cannot write {}: {e} (a {who} process started again on this run will search from estimator.start_head)",
                                file.path().display()
                            );
                        }
                        Err(_) => {}
                    }
                }
            })?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            offered_at: None,
        })
    }

    /// Hands `psi` to the thread if it is valid, [`SAVE_EVERY`] s have passed since the last
    /// one of its run, and the thread is free. Never waits. Whether it was handed over.
    pub fn offer(&mut self, psi: &HeadPose) -> bool {
        if psi.valid == 0
            || self
                .offered_at
                .is_some_and(|(run, t)| run == psi.run_id && psi.t_sim_capture - t < SAVE_EVERY)
        {
            return false;
        }
        let sent = self
            .tx
            .as_ref()
            .is_some_and(|tx| tx.try_send(Job::Save(SavedPose::of(psi))).is_ok());
        if sent {
            self.offered_at = Some((psi.run_id, psi.t_sim_capture));
        }
        sent
    }

    /// Removes the file (the run is over), after any save under way.
    pub fn remove(&mut self) {
        self.offered_at = None;
        if let Some(tx) = &self.tx {
            let _ = tx.send(Job::Remove);
        }
    }
}

impl Drop for PoseSaver {
    /// Waits for the thread to finish what it was given.
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn psi(run_id: u64, t: f64, x: f64) -> HeadPose {
        HeadPose {
            run_id,
            t_sim_capture: t,
            position: [x, 0.1, 1.2],
            orientation: [1.0, 0.0, 0.0, 0.0],
            valid: 1,
            ..HeadPose::default()
        }
    }

    fn file(tag: &str) -> PoseFile {
        let dir = std::env::temp_dir().join(format!("vision-resume-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("test dir");
        PoseFile::new(dir.join("pose.json"))
    }

    /// Offers `psi` until the saver's thread is free to take it (it takes one job at a time
    /// and never makes the caller wait); whether it took it within a second.
    fn offer_when_free(s: &mut PoseSaver, psi: &HeadPose) -> bool {
        (0..200).any(|_| {
            std::thread::sleep(std::time::Duration::from_millis(5));
            s.offer(psi)
        })
    }

    #[test]
    fn a_saved_pose_comes_back_for_its_run_only() {
        let f = file("run");
        assert_eq!(f.load(7), Ok(None), "no file yet");
        f.save(&SavedPose::of(&psi(7, 1.0, 2.5))).expect("written");
        let back = f.load(7).expect("readable").expect("saved");
        assert_eq!(back.as_head_pose().position, [2.5, 0.1, 1.2]);
        assert_eq!(back.t_sim, 1.0);
        assert_eq!(f.load(8), Ok(None), "another run's pose is not ours");
        f.remove().expect("removed");
        assert_eq!(f.load(7), Ok(None), "removed");
        f.remove().expect("removed");
    }

    #[test]
    fn saves_come_every_tenth_of_a_second_and_only_valid_ones() {
        let f = file("rate");
        let reader = PoseFile::new(f.path());
        let mut s = PoseSaver::new(f, "test").expect("thread");
        assert!(s.offer(&psi(1, 1.0, 1.0)));
        assert!(!s.offer(&psi(1, 1.05, 2.0)), "too soon");
        let invalid = HeadPose {
            valid: 0,
            ..psi(1, 1.2, 3.0)
        };
        assert!(
            !offer_when_free(&mut s, &invalid),
            "an invalid ψ is never saved"
        );
        assert_eq!(
            reader.load(1).expect("readable").expect("saved").position[0],
            1.0
        );
        assert!(offer_when_free(&mut s, &psi(1, 1.1, 4.0)));
        assert!(
            offer_when_free(&mut s, &psi(2, 0.0, 5.0)),
            "a new run saves at once"
        );
        drop(s);
        assert_eq!(
            reader.load(2).expect("readable").expect("saved").position[0],
            5.0
        );
        reader.remove().expect("removed");
    }

    #[test]
    fn the_saver_writes_from_its_thread_and_removes_at_the_end() {
        let f = file("saver");
        let reader = PoseFile::new(f.path());
        let mut s = PoseSaver::new(f, "test").expect("thread");
        assert!(s.offer(&psi(3, 1.0, 7.0)));
        assert!(!s.offer(&psi(3, 1.05, 8.0)), "too soon");
        s.remove();
        assert!(
            offer_when_free(&mut s, &psi(3, 2.0, 9.0)),
            "a save after the removal"
        );
        drop(s);
        let back = reader.load(3).expect("readable").expect("saved");
        assert_eq!(back.position[0], 9.0, "the last ψ handed over is on disk");
        let mut s = PoseSaver::new(PoseFile::new(reader.path()), "test").expect("thread");
        s.remove();
        drop(s);
        assert_eq!(reader.load(3), Ok(None), "removed");
    }

    #[test]
    fn a_bad_file_is_an_error_that_names_it() {
        let f = file("bad");
        std::fs::write(f.path(), "{\"run_id\": 1}").expect("test file");
        let e = f.load(1).expect_err("a bad file");
        assert!(
            e.contains("pose.json") && e.contains("not a saved pose"),
            "{e}"
        );
        std::fs::write(
            f.path(),
            "{\"run_id\":1,\"t_sim\":1.0,\"position\":[0,0,0],\"orientation\":[2,0,0,0]}",
        )
        .expect("test file");
        let e = f.load(1).expect_err("a bad file");
        assert!(e.contains("no valid pose"), "{e}");
        std::fs::remove_file(f.path()).expect("test file");
    }
}
