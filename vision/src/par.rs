//! A small persistent team of threads that splits one computation into independent parts
//! (the spheres of a fitness evaluation, the row bands of a frame), so that one frame's work
//! uses the second core instead of waiting for it.
//!
//! [`Team::for_each`] runs `f(0) … f(n − 1)`, each part exactly once, on the calling thread
//! and the helpers, and returns when all are done. Parts are claimed one at a time from a
//! shared counter, so **the caller never waits for a part no helper has started**: a helper
//! that is asleep, descheduled or slow to wake only means the caller does more parts itself.
//! The caller waits only for parts a helper has claimed and not yet finished; if such a wait
//! is long (the helper was descheduled on a loaded machine), the next
//! [`Team::BACKOFF_JOBS`] jobs run on the caller alone.
//!
//! Determinism is the caller's: each part must compute the same thing whichever thread runs
//! it (write its own slots, read only shared data), and results are combined by the caller
//! in part order — then the outcome is bit-identical to a serial loop for any team size.
//!
//! Helpers spin for [`Team::spin`] after their last part (a frame's next evaluation comes
//! within microseconds), then sleep (`std::thread::park`) until the next job; a job wakes a
//! sleeping helper. A helper inherits the creating thread's scheduling policy (SCHED_FIFO in
//! a real-time run).

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

/// Parts of one job at most (16 bits of the job word).
pub const MAX_PARTS: usize = 0xffff;

/// One part's function, as the job slot holds it (a pointer to the caller's reference).
type Job<'a> = &'a (dyn Fn(usize) + Sync);

struct Shared {
    /// The job word: generation (upper 32 bits), parts (16 bits), next unclaimed part
    /// (lower 16 bits). Claiming a part is one atomic step on it, so a helper can never claim
    /// a part of a job other than the one whose generation it read.
    word: AtomicU64,
    /// The current job: the address of the caller's `Job` reference (valid while a part of
    /// the job is unfinished).
    job: AtomicUsize,
    /// Parts of the current job finished by helpers.
    done: AtomicUsize,
    /// A part panicked in a helper (the caller re-raises it).
    panicked: AtomicBool,
    /// The team is being dropped.
    stop: AtomicBool,
    /// Per helper: asleep (or about to be).
    sleeping: Vec<AtomicBool>,
    /// How long a helper spins for the next job before it sleeps.
    spin: Duration,
}

const PART_BITS: u32 = 16;
const MASK: u64 = 0xffff;

fn unpack(w: u64) -> (u64, usize, usize) {
    (
        w >> 32,
        ((w >> PART_BITS) & MASK) as usize,
        (w & MASK) as usize,
    )
}

/// A calling thread and `threads − 1` helper threads (see the module documentation).
pub struct Team {
    shared: Arc<Shared>,
    helpers: Vec<(Thread, JoinHandle<()>)>,
    /// Taken while a job runs: a second thread calling [`Team::for_each`] at the same time
    /// runs its parts serially instead.
    busy: AtomicBool,
    /// Jobs still to run on the caller alone after a helper kept it waiting too long.
    serial_left: AtomicU32,
    threads: usize,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team")
            .field("threads", &self.threads)
            .field("spin", &self.shared.spin)
            .finish()
    }
}

impl Team {
    /// A caller kept waiting longer than this for a part a helper holds (descheduled: the
    /// machine's cores are busy with other work) runs the next [`Team::BACKOFF_JOBS`] jobs
    /// alone, so that a loaded machine costs at most one such wait per that many jobs.
    pub const WAIT_LIMIT: Duration = Duration::from_micros(200);
    /// See [`Team::WAIT_LIMIT`] (about two frames' fitness evaluations).
    pub const BACKOFF_JOBS: u32 = 256;

    /// The default spin of a helper after its last part.
    pub const SPIN: Duration = Duration::from_micros(100);

    /// A team of `threads` threads in all (the caller counts as one; 0 or 1: no helper, every
    /// part runs on the caller), helpers named `{name}-{k}`, spinning [`Team::SPIN`] before
    /// they sleep. Errors if a thread cannot be started.
    pub fn new(threads: usize, name: &str) -> std::io::Result<Self> {
        Self::with_spin(threads, name, Self::SPIN)
    }

    /// [`Team::new`] with helpers spinning `spin` before they sleep.
    pub fn with_spin(threads: usize, name: &str, spin: Duration) -> std::io::Result<Self> {
        let n = threads.max(1) - 1;
        let shared = Arc::new(Shared {
            word: AtomicU64::new(0),
            job: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            sleeping: (0..n).map(|_| AtomicBool::new(false)).collect(),
            spin,
        });
        let mut helpers = Vec::with_capacity(n);
        for k in 0..n {
            let s = Arc::clone(&shared);
            let handle = std::thread::Builder::new()
                .name(format!("{name}-{}", k + 1))
                .spawn(move || helper(&s, k))?;
            helpers.push((handle.thread().clone(), handle));
        }
        Ok(Self {
            shared,
            helpers,
            busy: AtomicBool::new(false),
            serial_left: AtomicU32::new(0),
            threads: n + 1,
        })
    }

    /// Wakes the sleeping helpers ahead of a job (a frame arrived: they are spinning by the
    /// time its first evaluation comes, instead of waking during it). They sleep again after
    /// [`Team::spin`] without a job.
    pub fn wake(&self) {
        for ((thread, _), sleeping) in self.helpers.iter().zip(&self.shared.sleeping) {
            if sleeping.load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
    }

    /// Threads in the team, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// How long a helper spins for the next job before it sleeps.
    pub fn spin(&self) -> Duration {
        self.shared.spin
    }

    /// Runs `f(i)` for every `i` in `0..n` exactly once, on this thread and the helpers, and
    /// returns when all are done (see the module documentation). A panic in a part is
    /// re-raised here. With no helper, one part, or more than [`MAX_PARTS`], a plain loop.
    pub fn for_each(&self, n: usize, f: impl Fn(usize) + Sync) {
        if self.helpers.is_empty() || n <= 1 || n > MAX_PARTS {
            (0..n).for_each(f);
            return;
        }
        let left = self.serial_left.load(Ordering::Relaxed);
        if left > 0 {
            self.serial_left.store(left - 1, Ordering::Relaxed);
            (0..n).for_each(f);
            return;
        }
        if self
            .busy
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            (0..n).for_each(f);
            return;
        }
        let s = &*self.shared;
        let job: Job = &f;
        s.job.store(&job as *const Job as usize, Ordering::Relaxed);
        s.done.store(0, Ordering::Relaxed);
        let (gen, _, _) = unpack(s.word.load(Ordering::Relaxed));
        let word = ((gen + 1) & 0xffff_ffff) << 32 | (n as u64) << PART_BITS;
        // SeqCst: pairs with a helper's `sleeping` store and re-check (no lost wake-up); it
        // also releases the job slot to the helpers.
        s.word.store(word, Ordering::SeqCst);
        for ((thread, _), sleeping) in self.helpers.iter().zip(&s.sleeping) {
            if sleeping.load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        let mut mine = 0;
        // A panic here must still wait for the helpers' parts (they call `f`, on this stack).
        let own = catch_unwind(AssertUnwindSafe(|| loop {
            // Only this thread starts jobs, so the generation cannot change under it; the
            // counter may run past n (a helper never claims beyond n).
            let (_, _, i) = unpack(s.word.fetch_add(1, Ordering::Relaxed));
            if i >= n {
                break;
            }
            mine += 1;
            f(i);
        }));
        if own.is_err() {
            // Claim the parts left, not to run them: the job is abandoned.
            while unpack(s.word.fetch_add(1, Ordering::Relaxed)).2 < n {
                mine += 1;
            }
        }
        // Parts a helper claimed and has not finished yet.
        let mut waited = 0u32;
        let mut yielding: Option<Instant> = None;
        while s.done.load(Ordering::Acquire) + mine < n {
            // A part takes about a µs: longer, the helper holding it was descheduled (a
            // loaded machine), so let it run.
            waited += 1;
            if waited < 64 {
                core::hint::spin_loop();
            } else {
                yielding.get_or_insert_with(Instant::now);
                std::thread::yield_now();
            }
        }
        if yielding.is_some_and(|t| t.elapsed() > Self::WAIT_LIMIT) {
            // The helpers cannot keep up (the cores are busy with other work): the next jobs
            // run on this thread alone, then the helpers are tried again.
            self.serial_left
                .store(Self::BACKOFF_JOBS, Ordering::Relaxed);
        }
        self.busy.store(false, Ordering::Release);
        if let Err(p) = own {
            s.panicked.store(false, Ordering::Relaxed);
            resume_unwind(p);
        }
        if s.panicked.swap(false, Ordering::Relaxed) {
            resume_unwind(Box::new("a part of a Team job panicked in a helper thread"));
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        for (thread, handle) in self.helpers.drain(..) {
            thread.unpark();
            let _ = handle.join();
        }
    }
}

/// A helper's loop: wait for a job newer than the last one seen, claim and run its parts.
fn helper(s: &Shared, k: usize) {
    // Generation 0 is the word's initial value: the first job is generation 1 (it may be
    // posted before this thread runs).
    let mut seen = 0;
    loop {
        let mut since = Instant::now();
        let gen = loop {
            if s.stop.load(Ordering::Relaxed) {
                return;
            }
            let (g, _, _) = unpack(s.word.load(Ordering::Acquire));
            if g != seen {
                break g;
            }
            let idle = since.elapsed();
            if idle < s.spin {
                // Spin a few µs (the next evaluation of a frame), then yield while still
                // waiting, so that a loaded machine's other threads get the core.
                if idle < Duration::from_micros(5) {
                    core::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
                continue;
            }
            s.sleeping[k].store(true, Ordering::SeqCst);
            if unpack(s.word.load(Ordering::SeqCst)).0 == seen && !s.stop.load(Ordering::SeqCst) {
                std::thread::park();
            }
            s.sleeping[k].store(false, Ordering::SeqCst);
            since = Instant::now();
        };
        seen = gen;
        loop {
            let w = s.word.load(Ordering::Acquire);
            let (g, n, i) = unpack(w);
            if g != gen || i >= n {
                break;
            }
            if s.word
                .compare_exchange_weak(w, w + 1, Ordering::AcqRel, Ordering::Relaxed)
                .is_err()
            {
                continue;
            }
            // The claim succeeded in generation `gen` with part `i` unfinished, so the caller
            // is still inside `for_each` of that job and its job slot is that job's.
            let addr = s.job.load(Ordering::Relaxed);
            // SAFETY: `addr` is the address of the caller's `Job` reference, which lives until
            // the caller has seen this part's `done` increment below.
            let f: Job = unsafe { *(addr as *const Job) };
            if catch_unwind(AssertUnwindSafe(|| f(i))).is_err() {
                s.panicked.store(true, Ordering::Relaxed);
            }
            s.done.fetch_add(1, Ordering::Release);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_runs_exactly_once_for_any_team_size() {
        for threads in [1, 2, 3] {
            let team = Team::new(threads, "test").expect("team");
            for n in [0, 1, 2, 7, 64, 1000] {
                let hits: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
                for _ in 0..50 {
                    team.for_each(n, |i| {
                        hits[i].fetch_add(1, Ordering::Relaxed);
                    });
                }
                assert!(
                    hits.iter().all(|h| h.load(Ordering::Relaxed) == 50),
                    "threads {threads}, n {n}"
                );
            }
        }
    }

    #[test]
    fn a_sleeping_helper_is_woken_and_takes_parts() {
        let team = Team::with_spin(2, "test", Duration::ZERO).expect("team");
        let helper_parts = AtomicU32::new(0);
        let me = std::thread::current().id();
        for _ in 0..200 {
            std::thread::sleep(Duration::from_micros(200));
            team.for_each(8, |_| {
                std::thread::sleep(Duration::from_micros(100));
                if std::thread::current().id() != me {
                    helper_parts.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
        assert!(helper_parts.load(Ordering::Relaxed) > 0);
    }

    #[test]
    fn a_panic_in_a_part_reaches_the_caller() {
        let team = Team::new(2, "test").expect("team");
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.for_each(64, |i| {
                std::thread::sleep(Duration::from_micros(10));
                assert!(i != 40, "part 40");
            })
        }));
        assert!(r.is_err());
        // The team still works.
        let count = AtomicU32::new(0);
        team.for_each(16, |_| {
            count.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(count.load(Ordering::Relaxed), 16);
    }
}
