//! The plant's exteroceptive sensors: the head camera, rendered on a thread of its own and
//! published as zero-copy frames (`camera.source = "vision"`), or the motion capture that
//! publishes the exact ψ (`camera.source = "truth"`).
//!
//! The camera thread owns its iceoryx2 node (`plant-camera-{pid}`) and the renderer; the
//! physics loop hands it the true head pose of every `1/(rate·dt)`-th state over a channel of
//! one slot. In real time a frame whose slot is still taken (the previous one still
//! rendering) is dropped and counted, so rendering never delays a physics period; in
//! lockstep the loop waits for the slot, so every frame is rendered and the run stays
//! deterministic.

use std::thread::JoinHandle;

use anyhow::{Context, Result};
use camera::image::ImageViewMut;
use camera::{CameraConfig, CourseConfig, HeadCamera};
use common::msg::{frame_flags, FrameHeader, HeadPose};
use crossbeam_channel::{bounded, Sender, TrySendError};
use ipc::node::Node;
use ipc::service::Domain;
use ipc::timing::Timings;
use ipc::{monotonic_ns, Publisher};
use nalgebra::Isometry3;

use crate::eval::Mocap;

/// One frame to render: the state it shows and the true head pose then.
#[derive(Debug, Clone, Copy)]
pub(super) struct Job {
    run_id: u64,
    state_seq: u64,
    t_sim: f64,
    stamp_capture_ns: u64,
    head: Isometry3<f64>,
}

/// What the sensors did, for `summary.json`.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct SensorCounts {
    /// Camera frames published.
    pub camera_frames: u64,
    /// Frames not rendered because the camera thread was still busy (real time).
    pub camera_frames_dropped: u64,
    /// Frames that could not be published (every shared-memory slot held by readers).
    pub camera_frames_unpublished: u64,
    /// Motion-capture ψ published.
    pub mocap_poses: u64,
}

/// Where ψ comes from, as the plant provides it.
pub(super) enum Sensors {
    /// The camera thread.
    Camera {
        /// Feeds the thread; `None` once closed.
        jobs: Option<Sender<Job>>,
        /// The thread, returning its timings and counts.
        thread: Option<JoinHandle<Result<(Timings, SensorCounts)>>>,
        /// Frames dropped because the thread was busy.
        dropped: u64,
        /// Wait for the slot instead of dropping (lockstep).
        wait: bool,
    },
    /// The motion capture.
    Mocap {
        /// Its publisher on `{domain}/vision/psi`.
        psi: Publisher<HeadPose>,
        /// The motion capture.
        mocap: Mocap,
        /// ψ published.
        seq: u64,
    },
}

impl Sensors {
    /// The sensors `cfg` asks for, on `domain` (the camera thread's own node) or through
    /// `node` (the motion capture). `lockstep`: never drop a frame. `rt_priority` > 0: the
    /// camera thread asks for SCHED_FIFO at it.
    pub fn start(
        cfg: &CameraConfig,
        course: &CourseConfig,
        scene: &common::Scene,
        domain: &Domain,
        node: &Node,
        lockstep: bool,
        rt_priority: i32,
    ) -> Result<Self> {
        Ok(match cfg.source {
            camera::Source::Truth => Sensors::Mocap {
                psi: node.output::<HeadPose>()?,
                mocap: Mocap::new(cfg, scene),
                seq: 0,
            },
            camera::Source::Vision => {
                let head = HeadCamera::new(cfg, course, &scene.target_pose());
                let (tx, rx) = bounded::<Job>(1);
                let domain = domain.clone();
                let thread = std::thread::Builder::new()
                    .name("camera".into())
                    .spawn(move || {
                        if rt_priority > 0 {
                            let got = ipc::node::realtime_scheduling(rt_priority);
                            eprintln!("plant: camera thread scheduling: {got}");
                        }
                        camera_thread(head, &domain, rx)
                    })
                    .context("cannot start the camera thread")?;
                Sensors::Camera {
                    jobs: Some(tx),
                    thread: Some(thread),
                    dropped: 0,
                    wait: lockstep,
                }
            }
        })
    }

    /// The sensors' reading of state `state_seq` (at `t_sim`, published at
    /// `stamp_capture_ns`) with the head truly at `head`: the motion capture's ψ, which it
    /// returns, or a frame handed to the camera thread.
    pub fn capture(
        &mut self,
        run_id: u64,
        state_seq: u64,
        t_sim: f64,
        stamp_capture_ns: u64,
        head: &Isometry3<f64>,
    ) -> Result<Option<HeadPose>> {
        match self {
            Sensors::Mocap { psi, mocap, seq } => {
                let mut m = mocap.psi(head, state_seq, t_sim);
                m.run_id = run_id;
                m.seq = *seq;
                m.stamp_capture_ns = stamp_capture_ns;
                psi.publish_stamped(&mut m)?;
                *seq += 1;
                return Ok(Some(m));
            }
            Sensors::Camera {
                jobs,
                dropped,
                wait,
                thread,
            } => {
                let job = Job {
                    run_id,
                    state_seq,
                    t_sim,
                    stamp_capture_ns,
                    head: *head,
                };
                let Some(tx) = jobs else { return Ok(None) };
                let sent = if *wait {
                    tx.send(job).is_ok()
                } else {
                    match tx.try_send(job) {
                        Ok(()) => true,
                        Err(TrySendError::Full(_)) => {
                            *dropped += 1;
                            true
                        }
                        Err(TrySendError::Disconnected(_)) => false,
                    }
                };
                if !sent {
                    // The thread ended early: its error is the reason.
                    *jobs = None;
                    if let Some(t) = thread.take() {
                        match t.join() {
                            Ok(Err(e)) => return Err(e.context("the camera thread stopped")),
                            Ok(Ok(_)) => anyhow::bail!("the camera thread stopped"),
                            Err(_) => anyhow::bail!("the camera thread panicked"),
                        }
                    }
                }
            }
        }
        Ok(None)
    }

    /// Ends the sensors (the camera thread sends the run's last, empty frame) and returns
    /// their timings and counts.
    pub fn finish(self) -> Result<(Timings, SensorCounts)> {
        match self {
            Sensors::Mocap { seq, .. } => Ok((
                Timings::new(),
                SensorCounts {
                    mocap_poses: seq,
                    ..SensorCounts::default()
                },
            )),
            Sensors::Camera {
                jobs,
                thread,
                dropped,
                ..
            } => {
                drop(jobs);
                let Some(t) = thread else {
                    return Ok((Timings::new(), SensorCounts::default()));
                };
                let (timings, mut counts) = t
                    .join()
                    .map_err(|_| anyhow::anyhow!("the camera thread panicked"))??;
                counts.camera_frames_dropped = dropped;
                Ok((timings, counts))
            }
        }
    }
}

fn camera_thread(
    mut head: HeadCamera,
    domain: &Domain,
    jobs: crossbeam_channel::Receiver<Job>,
) -> Result<(Timings, SensorCounts)> {
    let node = Node::join(domain, "plant-camera")?;
    let frames = node.frame_output(head.frame_bytes())?;
    let mut timings = Timings::new();
    let mut counts = SensorCounts::default();
    let template = head.header();
    let len = head.frame_bytes();
    let (mut seq, mut run_id) = (0u64, 0u64);
    loop {
        let job = match jobs.recv_timeout(std::time::Duration::from_millis(100)) {
            Ok(j) => j,
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                // Idle (the plant waits for a peer): deliver the last frame to late joiners.
                frames.update_connections()?;
                continue;
            }
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
        };
        // Rendered straight into the loaned shared-memory sample: no copy.
        let (mut t0, mut rendered, mut fit) = (0, 0, Ok(()));
        let result = frames.publish_with(len, |h, px| {
            t0 = monotonic_ns();
            fit = ImageViewMut::new(
                px,
                template.width,
                template.height,
                template.stride as usize,
            )
            .and_then(|mut view| head.render_into(&job.head, job.state_seq, &mut view));
            rendered = monotonic_ns();
            *h = FrameHeader {
                run_id: job.run_id,
                seq,
                state_seq: job.state_seq,
                t_sim: job.t_sim,
                stamp_capture_ns: job.stamp_capture_ns,
                stamp_rendered_ns: rendered,
                ..template
            };
        });
        fit.context("the camera's frame does not fit its sample")?;
        match result {
            Ok(_) => {
                timings.record("camera_render", rendered as i64 - t0 as i64);
                timings.record(
                    "state_to_frame_rendered",
                    rendered as i64 - job.stamp_capture_ns as i64,
                );
                counts.camera_frames += 1;
                timings.record(
                    "frame_rendered_to_published",
                    monotonic_ns() as i64 - rendered as i64,
                );
            }
            Err(_) => counts.camera_frames_unpublished += 1,
        }
        seq += 1;
        run_id = job.run_id;
    }
    // The run's last frame: no pixels, the SHUTDOWN flag.
    let _ = frames.publish_with(0, |h, _| {
        *h = template;
        h.run_id = run_id;
        h.seq = seq;
        h.flags = frame_flags::SHUTDOWN;
    });
    Ok((timings, counts))
}
