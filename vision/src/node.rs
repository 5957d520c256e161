//! The vision process: camera frames in (`{domain}/camera/image`, read in place in shared
//! memory), ψ out (`{domain}/vision/psi`), by the [`Tracker`]. It knows the camera model, the
//! marker model and the surveyed course map from the config, and nothing of the plant but the
//! frames: it never receives the true head pose.
//!
//! The estimator reads each frame's pixels in the shared-memory sample itself (no copy).
//! Frames are taken newest first (a frame that arrives while the estimator works on the
//! previous one replaces any older unread one). A frame older than the one before, or one of
//! the wrong size or encoding, is dropped, counted and reported. A frame of a new plant run
//! (another `run_id`) restarts the tracker; the run's last frame (`SHUTDOWN`) ends the process
//! with `--once`, else it waits for the next run.
//!
//! The last valid ψ is saved ([`crate::resume`], `--pose-file`): a vision process started
//! on a run that has one (its predecessor was killed or stopped) starts its search there.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use camera::image::ImageView;
use camera::CourseConfig;

use crate::config::EstimatorSection;
use common::msg::{frame_flags, FrameHeader, HeadPose};
use ipc::config::ConfigFile;
use ipc::monotonic_ns;
use ipc::node::{Next, Node};
use ipc::service::{Domain, Topic};
use serde::Serialize;

use crate::pipeline::Tracker;
use crate::resume::{PoseFile, PoseSaver};

/// `vision run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The config and the domain.
    #[command(flatten)]
    pub peer: ipc::cli::PeerArgs,
    /// Where to write vision.mcap (each ψ published; unless `--no-log` or `run.log = false`),
    /// timing_vision.json and summary_vision.json (nothing if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exit when the plant ends its run (else wait for the next run on the domain).
    #[arg(long)]
    pub once: bool,
    /// Ask for SCHED_FIFO at this priority (1..99; 0 = stay SCHED_OTHER), for real-time
    /// runs on a loaded machine. Needs root or CAP_SYS_NICE; without it the process says so.
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
    /// Where the last valid ψ is saved for a vision process started again on the same run
    /// (default: `biped-{domain}-vision-pose.json` in the temporary directory).
    #[arg(long)]
    pub pose_file: Option<PathBuf>,
}

/// What the vision process did (`summary_vision.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    /// Frames received.
    pub frames: u64,
    /// ψ published.
    pub published: u64,
    /// Valid ψ among them.
    pub valid: u64,
    /// Frames older than the one before, dropped.
    pub stale_frames: u64,
    /// Frames of the wrong size or encoding, refused.
    pub refused_frames: u64,
    /// Plant runs served.
    pub runs: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
    /// Runs joined mid-way whose search started at the pose a predecessor saved.
    pub resumed: u64,
    /// Where the last valid ψ was saved.
    pub pose_file: String,
}

/// On a run's first frame: start `tracker` at the pose a predecessor saved for this run, if
/// there is one; say which prior the search starts from when it joins a run mid-way.
fn resume(tracker: &mut Tracker, file: &PoseFile, h: &FrameHeader, summary: &mut Summary) {
    match file.load(h.run_id) {
        Ok(Some(p)) => {
            tracker.start_from(p.as_head_pose().pose());
            summary.resumed += 1;
            eprintln!(
                "vision: joining the run at t = {:.3} s: the search starts at the ψ saved at t = {:.3} s ({})",
                h.t_sim,
                p.t_sim,
                file.path().display()
            );
        }
        Ok(None) if h.t_sim > 1.0 => eprintln!(
            "vision: joining the run at t = {:.3} s with no saved ψ of it in {}: the search starts at estimator.start_head, and ψ may lock a course period (repeating marker codes) away or not at all",
            h.t_sim,
            file.path().display()
        ),
        Ok(None) => {}
        Err(e) => eprintln!("vision: {e}: the search starts at estimator.start_head"),
    }
}

/// Counts a refused frame and says why: the first three, then at most every 2 s.
fn refuse(summary: &mut Summary, note: &mut Instant, why: &str) {
    summary.refused_frames += 1;
    if summary.refused_frames <= 3 || note.elapsed().as_secs() >= 2 {
        eprintln!(
            "vision: refused: {why} ({} refused so far)",
            summary.refused_frames
        );
        *note = Instant::now();
    }
}

/// Run until SIGINT/SIGTERM (or, with `--once`, the end of the plant's run).
pub fn run(args: &RunArgs) -> Result<Summary> {
    let file = ConfigFile::load(&args.peer.config)?;
    // This process's own `[estimator]`, and the surveyed world it matches against (`[course]`,
    // `[scene]`). What it knows of the camera (its model and nominal mount) comes with every
    // frame, as a camera driver's camera info: it reads nothing of the plant's `[camera]`.
    let course: CourseConfig = file.section("course")?;
    let cfg: EstimatorSection = file.section("estimator")?;
    course.validate().map_err(anyhow::Error::msg)?;
    cfg.validate().map_err(anyhow::Error::msg)?;
    if args.rt_priority > 0 {
        // Before the tracker: the estimator's helper threads inherit the policy.
        let got = ipc::node::realtime_scheduling(args.rt_priority);
        eprintln!("vision: real-time scheduling: {got}");
    }
    let new_tracker = |h: &FrameHeader| -> Result<Tracker, String> {
        let calibration = camera::Calibration::of_frame(h)?;
        Tracker::new(&cfg, &calibration, &course, &file.scene)
    };
    // Made at each run's first frame, from that frame's calibration.
    let mut tracker: Option<Tracker> = None;
    let domain =
        Domain::new(&args.peer.domain).with_context(|| format!("--domain {}", args.peer.domain))?;
    let log = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            // The end-of-run files take their space now (a full disk does not take them).
            for (f, bytes) in [
                ("summary_vision.json", common::outfile::SUMMARY_BYTES),
                ("timing_vision.json", common::outfile::TIMING_BYTES),
            ] {
                common::outfile::reserve(&d.join(f), bytes)
                    .with_context(|| format!("cannot reserve {}", d.join(f).display()))?;
            }
            let spec = logbook::LogbookSpec {
                raw: vec![logbook::RawTopic::of::<HeadPose>("/vision/psi")],
                name: "vision".into(),
                ..Default::default()
            };
            args.peer
                .logs(&file)
                .then(|| {
                    logbook::Logbook::create(&d.join("vision.mcap"), spec)
                        .context("cannot create vision.mcap")
                })
                .transpose()?
        }
        None => None,
    };
    if args.rt_priority > 0 {
        if let Some(l) = &log {
            eprintln!("vision: log {}", l.realtime());
        }
    }
    let pose_file = args
        .pose_file
        .clone()
        .map_or_else(|| PoseFile::for_domain(&domain), PoseFile::new);
    let mut saver = PoseSaver::new(pose_file.clone(), "vision")
        .context("cannot start the thread that saves the pose")?;
    let mut node = Node::join(&domain, "vision")?;
    let frames = node.frame_input()?;
    let psi_out = node.output::<HeadPose>()?;
    eprintln!(
        "vision: estimating ψ from {} into {}",
        domain.service_name(Topic::CameraImage),
        domain.service_name(Topic::HeadPose)
    );
    let mut summary = Summary::default();
    let mut run: Option<u64> = None;
    let mut last_seq: Option<u64> = None;
    let mut refused_note = Instant::now();
    let mut first_frame_t: Option<f64> = None;
    let mut first_valid = false;
    loop {
        let frame = match node.next(&frames)? {
            Next::Stop => {
                summary.interrupted = true;
                break;
            }
            Next::Input(f) => f,
        };
        let received = monotonic_ns();
        let h = *frame.header();
        if run != Some(h.run_id) {
            if run.is_some() {
                eprintln!("vision: a new plant run: the tracker starts again");
            }
            tracker = None;
            run = Some(h.run_id);
            last_seq = None;
            summary.runs += 1;
            first_frame_t = None;
            first_valid = false;
        }
        if tracker.is_none() && h.flags & frame_flags::SHUTDOWN == 0 {
            match new_tracker(&h) {
                Ok(mut t) => {
                    resume(&mut t, &pose_file, &h, &mut summary);
                    tracker = Some(t);
                }
                Err(e) => {
                    summary.frames += 1;
                    refuse(&mut summary, &mut refused_note, &e);
                    continue;
                }
            }
        }
        if h.flags & frame_flags::SHUTDOWN != 0 {
            saver.remove();
            eprintln!("vision: the plant ended its run");
            if args.once {
                break;
            }
            eprintln!("vision: waiting for the next plant run");
            continue;
        }
        summary.frames += 1;
        node.hop("frame_published_to_vision", h.stamp_publish_ns, received);
        if last_seq.is_some_and(|s| h.seq <= s) {
            summary.stale_frames += 1;
            continue;
        }
        last_seq = Some(h.seq);
        let Some(tracker) = tracker.as_mut() else {
            continue;
        };
        if let Err(e) = tracker.check_frame(&h, frame.pixels().len()) {
            refuse(&mut summary, &mut refused_note, &e);
            continue;
        }
        // The estimator reads the pixels in the shared-memory sample itself: no copy.
        let t0 = monotonic_ns();
        let view = ImageView::new(frame.pixels(), h.width, h.height, h.stride as usize);
        let mut psi = match view {
            Ok(v) => tracker.track(&v, &h),
            Err(e) => {
                // check_frame above makes this unreachable; refuse rather than guess.
                summary.refused_frames += 1;
                eprintln!("vision: refused frame {}: {e}", h.seq);
                continue;
            }
        };
        drop(frame);
        node.hop_to_now("estimate", t0);
        psi.run_id = h.run_id;
        psi.seq = summary.published;
        psi_out.publish_stamped(&mut psi)?;
        node.hop(
            "capture_to_psi_published",
            h.stamp_capture_ns,
            psi.stamp_publish_ns,
        );
        node.hop(
            "frame_published_to_psi_published",
            h.stamp_publish_ns,
            psi.stamp_publish_ns,
        );
        summary.published += 1;
        summary.valid += u64::from(psi.valid != 0);
        let t_first = *first_frame_t.get_or_insert(h.t_sim);
        if psi.valid != 0 && !first_valid {
            first_valid = true;
            eprintln!(
                "vision: first valid ψ at t = {:.3} s, {:.3} s after this process's first frame",
                h.t_sim,
                h.t_sim - t_first
            );
        }
        let t_save = monotonic_ns();
        if saver.offer(&psi) {
            node.hop_to_now("pose_offered", t_save);
        }
        if let Some(l) = &log {
            l.message(0, logbook::time_ns(psi.t_sim_capture), &psi)?;
        }
    }
    if let Some(l) = log {
        let w = l.finish().context("cannot write vision.mcap")?;
        eprintln!(
            "vision: {} ψ logged (the writer at most {} behind; {} waits for it, {} dropped)",
            w.messages, w.max_backlog, w.waits, w.dropped
        );
    }
    summary.pose_file = pose_file.path().display().to_string();
    drop(saver);
    eprintln!(
        "vision: {} frames, {} ψ published ({} valid), {} stale and {} refused frames dropped",
        summary.frames,
        summary.published,
        summary.valid,
        summary.stale_frames,
        summary.refused_frames
    );
    if let Some(d) = &args.out {
        common::outfile::write(
            &d.join("summary_vision.json"),
            serde_json::to_string_pretty(&summary)? + "\n",
        )?;
    }
    node.write_timings(
        args.out
            .as_ref()
            .map(|d| d.join("timing_vision.json"))
            .as_deref(),
    )?;
    Ok(summary)
}
