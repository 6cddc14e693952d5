//! A time line of what each thread did: which phase of the iteration it was in and whether
//! it was on a core, sampled every fraction of a millisecond while a closure runs
//! ([`record`]), and drawn as text, one row a thread ([`Timeline::render`]).
//!
//! The trainer marks its phases on the thread doing them ([`enter`]: a thread-local store,
//! nothing when no time line is being recorded). A sampler thread reads every registered
//! thread's phase and CPU clock; a thread on a core without a phase of its own is doing work
//! another thread handed it (a share of a matrix product, of a batch of environment steps).
//! The threads are the caller's, the current rayon pool's and any the trainer starts while
//! recording (the rollout's second worker).

use std::cell::RefCell;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A phase of an iteration, as a thread marks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Phase {
    /// No phase of its own: idle, or working for another thread.
    None = 0,
    /// The trainer's own work between the phases below (noise, bookkeeping).
    Trainer,
    /// The policy, value function or discriminator run forward (no autodiff).
    Inference,
    /// Environments stepping.
    Simulation,
    /// Waiting for the other rollout worker.
    Wait,
    /// The observation normaliser taking a step's observations.
    Normaliser,
    /// The balancer and the reward mix.
    Balancer,
    /// The PPO update (advantages, epochs of minibatch steps).
    Ppo,
    /// The discriminator update (reference samples, minibatch steps).
    Disc,
}

const PHASES: [Phase; 9] = [
    Phase::None,
    Phase::Trainer,
    Phase::Inference,
    Phase::Simulation,
    Phase::Wait,
    Phase::Normaliser,
    Phase::Balancer,
    Phase::Ppo,
    Phase::Disc,
];

impl Phase {
    fn from_u8(value: u8) -> Phase {
        PHASES
            .get(usize::from(value))
            .copied()
            .unwrap_or(Phase::None)
    }

    /// The letter the phase is drawn with (`+` for work done for another thread).
    pub fn letter(self) -> char {
        match self {
            Phase::None => '+',
            Phase::Trainer => 'T',
            Phase::Inference => 'I',
            Phase::Simulation => 'S',
            Phase::Wait => 'W',
            Phase::Normaliser => 'N',
            Phase::Balancer => 'B',
            Phase::Ppo => 'P',
            Phase::Disc => 'D',
        }
    }

    /// What the phase is, for the legend and the summaries.
    pub fn name(self) -> &'static str {
        match self {
            Phase::None => "work for another thread",
            Phase::Trainer => "trainer",
            Phase::Inference => "inference",
            Phase::Simulation => "simulation",
            Phase::Wait => "waiting",
            Phase::Normaliser => "normaliser",
            Phase::Balancer => "balancer",
            Phase::Ppo => "PPO update",
            Phase::Disc => "discriminator update",
        }
    }
}

/// One registered thread, as the sampler sees it.
struct ThreadSlot {
    name: String,
    phase: AtomicU8,
    /// Set when the thread leaves the recording (its clock may no longer be read).
    gone: AtomicBool,
    /// The thread's CPU clock, where the platform gives one for another thread to read.
    clock: Option<ThreadClock>,
}

/// The threads of one recording.
pub(crate) struct Registry {
    slots: Mutex<Vec<Arc<ThreadSlot>>>,
}

thread_local! {
    /// This thread's slot in the recording it belongs to, if any.
    static SLOT: RefCell<Option<(Arc<Registry>, Arc<ThreadSlot>)>> = const { RefCell::new(None) };
}

/// Marks the current thread as being in `phase` until the guard drops (then the phase it
/// was in before); nothing when the thread is not being recorded.
pub fn enter(phase: Phase) -> PhaseGuard {
    let previous = SLOT.with(|slot| {
        slot.borrow()
            .as_ref()
            .map(|(_, s)| Phase::from_u8(s.phase.swap(phase as u8, Ordering::Relaxed)))
    });
    PhaseGuard { previous }
}

/// Restores the phase a thread was in before [`enter`].
#[must_use = "the phase lasts as long as the guard"]
pub struct PhaseGuard {
    previous: Option<Phase>,
}

impl Drop for PhaseGuard {
    fn drop(&mut self) {
        if let Some(previous) = self.previous {
            SLOT.with(|slot| {
                if let Some((_, s)) = slot.borrow().as_ref() {
                    s.phase.store(previous as u8, Ordering::Relaxed);
                }
            });
        }
    }
}

/// The recording the current thread belongs to, for a thread it starts to join.
pub(crate) fn current_registry() -> Option<Arc<Registry>> {
    SLOT.with(|slot| slot.borrow().as_ref().map(|(r, _)| Arc::clone(r)))
}

/// Leaves the recording when dropped.
pub(crate) struct Registration(());

impl Drop for Registration {
    fn drop(&mut self) {
        leave();
    }
}

impl Registry {
    /// Adds the current thread under `name`, unless it is in this recording already.
    pub(crate) fn join(self: &Arc<Self>, name: String) -> Registration {
        let already = SLOT.with(|slot| {
            slot.borrow()
                .as_ref()
                .is_some_and(|(r, _)| Arc::ptr_eq(r, self))
        });
        if !already {
            let slot = Arc::new(ThreadSlot {
                name,
                phase: AtomicU8::new(Phase::None as u8),
                gone: AtomicBool::new(false),
                clock: ThreadClock::of_current_thread(),
            });
            self.slots
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(Arc::clone(&slot));
            SLOT.with(|s| *s.borrow_mut() = Some((Arc::clone(self), slot)));
        }
        Registration(())
    }
}

fn leave() {
    SLOT.with(|slot| {
        if let Some((_, s)) = slot.borrow_mut().take() {
            s.gone.store(true, Ordering::Release);
        }
    });
}

/// A thread's CPU clock, readable from another thread.
#[derive(Clone, Copy)]
struct ThreadClock(#[cfg(target_os = "linux")] libc::clockid_t);

impl ThreadClock {
    #[cfg(target_os = "linux")]
    fn of_current_thread() -> Option<ThreadClock> {
        let mut clock: libc::clockid_t = 0;
        // SAFETY: pthread_self is the live calling thread; the call writes one clockid_t.
        let status = unsafe { libc::pthread_getcpuclockid(libc::pthread_self(), &mut clock) };
        (status == 0).then_some(ThreadClock(clock))
    }

    #[cfg(not(target_os = "linux"))]
    fn of_current_thread() -> Option<ThreadClock> {
        None
    }

    /// Seconds of CPU time the thread has used, or `None` once it has exited.
    #[cfg(target_os = "linux")]
    fn seconds(self) -> Option<f64> {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec through a pointer to a live local; a
        // clock of a thread that has exited gives an error, not undefined behaviour.
        let status = unsafe { libc::clock_gettime(self.0, &mut ts) };
        (status == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
    }

    #[cfg(not(target_os = "linux"))]
    fn seconds(self) -> Option<f64> {
        None
    }
}

/// One reading of one thread.
#[derive(Clone, Copy, Debug)]
struct Reading {
    /// Seconds since the recording started.
    t: f64,
    /// The thread's CPU seconds, NaN where unknown.
    cpu: f64,
    phase: Phase,
}

/// One thread's readings.
#[derive(Clone, Debug)]
pub struct Track {
    /// How the thread was registered ("trainer", "pool thread 1", "rollout worker 1").
    pub name: String,
    readings: Vec<Reading>,
}

/// The intervals between a track's readings: start, length, seconds of it on a core (from the
/// CPU clock, or all of it in a phase and none outside where the clock is unknown), and the
/// phase read at its end. The seconds on a core are not capped at the length: a sampler late
/// between a clock and the time it stamps on it moves CPU time into the next interval, and
/// capping would lose it from the totals.
fn intervals(track: &Track) -> impl Iterator<Item = (f64, f64, f64, Phase)> + '_ {
    track.readings.windows(2).filter_map(|w| {
        let dt = w[1].t - w[0].t;
        if dt <= 0.0 {
            return None;
        }
        let on_core = if w[1].cpu.is_finite() && w[0].cpu.is_finite() {
            (w[1].cpu - w[0].cpu).max(0.0)
        } else if w[1].phase == Phase::None {
            0.0
        } else {
            dt
        };
        Some((w[0].t, dt, on_core, w[1].phase))
    })
}

/// What every recorded thread did while the closure given to [`record`] ran.
#[derive(Clone, Debug)]
pub struct Timeline {
    /// Seconds the closure ran.
    pub seconds: f64,
    /// The sampling period asked for, in seconds.
    pub period: f64,
    /// One track per thread, in the order they joined.
    pub tracks: Vec<Track>,
}

/// One thread's seconds on a core, by phase, over a time line.
#[derive(Clone, Debug)]
pub struct ThreadSummary {
    pub name: String,
    /// Seconds on a core in each phase, in [`Phase`]'s order, `Phase::None` first.
    pub busy_s: Vec<(Phase, f64)>,
}

impl ThreadSummary {
    /// Seconds on a core in all phases.
    pub fn total_busy_s(&self) -> f64 {
        self.busy_s.iter().map(|(_, s)| s).sum()
    }
}

/// Runs `work` while sampling, every `period`, the phase and the CPU clock of the calling
/// thread, of every thread of the current rayon pool and of threads the trainer starts. Only
/// one recording should run at a time on a pool: a thread belongs to one at a time.
pub fn record<T>(period: Duration, work: impl FnOnce() -> T) -> (T, Timeline) {
    let registry = Arc::new(Registry {
        slots: Mutex::new(Vec::new()),
    });
    let caller_name = match rayon::current_thread_index() {
        Some(i) => format!("trainer (pool thread {i})"),
        None => "trainer".to_string(),
    };
    let caller = registry.join(caller_name);
    rayon::broadcast(|ctx| std::mem::forget(registry.join(format!("pool thread {}", ctx.index()))));
    let stop = AtomicBool::new(false);
    let (result, seconds, tracks) = std::thread::scope(|scope| {
        // The work starts once every thread has a first reading, so none of its CPU time
        // falls before the tracks begin (a loaded machine can be slow to start the sampler);
        // the sampler sends the instant its readings count from.
        let (started, epoch) = std::sync::mpsc::sync_channel(1);
        let sampler = scope.spawn(|| sample(&registry, &stop, started, period));
        // An error here means the sampler ended before its first sweep, which only a panic
        // does; joining it below passes the panic on.
        let epoch = epoch.recv().ok();
        let (result, seconds) = match epoch {
            Some(epoch) => {
                let result = work();
                (Some(result), epoch.elapsed().as_secs_f64())
            }
            None => (None, 0.0),
        };
        stop.store(true, Ordering::Release);
        let tracks = sampler
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        let result = result.expect("the sampler sends its start unless it panics");
        (result, seconds, tracks)
    });
    rayon::broadcast(|_| leave());
    drop(caller);
    let timeline = Timeline {
        seconds,
        period: period.as_secs_f64(),
        tracks,
    };
    (result, timeline)
}

/// The sampler's loop: a reading of every thread still there, every `period`, and a last one
/// when `stop` is set. The instant the readings count from goes to `started` once the first
/// ones are taken.
fn sample(
    registry: &Registry,
    stop: &AtomicBool,
    started: std::sync::mpsc::SyncSender<Instant>,
    period: Duration,
) -> Vec<Track> {
    let mut tracks: Vec<Track> = Vec::new();
    let epoch = Instant::now();
    let mut started = Some(started);
    loop {
        let done = stop.load(Ordering::Acquire);
        let slots = registry.slots.lock().unwrap_or_else(|e| e.into_inner());
        for (i, slot) in slots.iter().enumerate() {
            if i == tracks.len() {
                tracks.push(Track {
                    name: slot.name.clone(),
                    readings: Vec::new(),
                });
            }
            if slot.gone.load(Ordering::Acquire) {
                continue;
            }
            let cpu = slot.clock.and_then(ThreadClock::seconds);
            if cpu.is_none() && slot.clock.is_some() {
                continue; // exited between the check and the reading
            }
            tracks[i].readings.push(Reading {
                t: epoch.elapsed().as_secs_f64(),
                cpu: cpu.unwrap_or(f64::NAN),
                phase: Phase::from_u8(slot.phase.load(Ordering::Relaxed)),
            });
        }
        drop(slots);
        if let Some(started) = started.take() {
            // The receiver waits for this; if it is gone there is nobody to tell.
            let _ = started.send(epoch);
        }
        if done {
            return tracks;
        }
        std::thread::sleep(period);
    }
}

impl Timeline {
    /// Seconds on a core by phase, per thread.
    pub fn summaries(&self) -> Vec<ThreadSummary> {
        self.tracks
            .iter()
            .map(|track| {
                let mut busy_s: Vec<(Phase, f64)> = PHASES.iter().map(|&p| (p, 0.0)).collect();
                for (_, _, on_core, phase) in intervals(track) {
                    busy_s[phase as usize].1 += on_core;
                }
                ThreadSummary {
                    name: track.name.clone(),
                    busy_s,
                }
            })
            .collect()
    }

    /// The time line as text: a legend, one row of `columns` letters per thread (the phase it
    /// spent most of the column in; lower case when on a core under half of it, blank under a
    /// tenth), a row of how many cores were busy, then each thread's time on a core by phase.
    pub fn render(&self, columns: usize) -> String {
        let columns = columns.max(1);
        let width = self.seconds / columns as f64;
        let name_width = self.tracks.iter().map(|t| t.name.len()).max().unwrap_or(0);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:.1} ms, one column {:.2} ms, read every {:.2} ms. {}; lower case: on a core under half the column, blank: under a tenth",
            1e3 * self.seconds,
            1e3 * width,
            1e3 * self.period,
            PHASES[1..]
                .iter()
                .chain(std::iter::once(&Phase::None))
                .map(|p| format!("{} {}", p.letter(), p.name()))
                .collect::<Vec<_>>()
                .join(", "),
        );
        let mut cores = vec![0.0f64; columns];
        for track in &self.tracks {
            // Per column: seconds in each phase, and seconds on a core.
            let mut time = vec![[0.0f64; PHASES.len()]; columns];
            let mut busy = vec![0.0f64; columns];
            for (start, dt, on_core, phase) in intervals(track) {
                let share_on_core = (on_core / dt).min(1.0);
                // Split the interval over the columns it covers.
                let (mut t, end) = (start, start + dt);
                while t < end {
                    let mut c = ((t / width) as usize).min(columns - 1);
                    while c + 1 < columns && (c + 1) as f64 * width <= t {
                        c += 1;
                    }
                    let column_end = if c + 1 == columns {
                        end
                    } else {
                        (c + 1) as f64 * width
                    };
                    let piece = end.min(column_end) - t;
                    time[c][phase as usize] += piece;
                    busy[c] += piece * share_on_core;
                    let next = t + piece;
                    if next <= t {
                        break; // a remainder below the clock's resolution
                    }
                    t = next;
                }
            }
            let row: String = (0..columns)
                .map(|c| {
                    let share = busy[c] / width;
                    cores[c] += share;
                    // The phase the thread was on a core for most; `None` only if nothing else.
                    let phase = (1..PHASES.len())
                        .max_by(|&a, &b| time[c][a].total_cmp(&time[c][b]))
                        .filter(|&p| time[c][p] > 0.0)
                        .map_or(Phase::None, |p| PHASES[p]);
                    let letter = phase.letter();
                    if share < 0.1 {
                        ' '
                    } else if share < 0.5 {
                        if phase == Phase::None {
                            '.'
                        } else {
                            letter.to_ascii_lowercase()
                        }
                    } else {
                        letter
                    }
                })
                .collect();
            let _ = writeln!(out, "{:<name_width$} |{row}|", track.name);
        }
        let row: String = cores
            .iter()
            .map(|&c| char::from_digit(c.round().clamp(0.0, 9.0) as u32, 10).unwrap_or('?'))
            .collect();
        let _ = writeln!(out, "{:<name_width$} |{row}|", "cores busy");
        for summary in self.summaries() {
            let total = summary.total_busy_s();
            let parts: Vec<String> = summary
                .busy_s
                .iter()
                .filter(|(_, s)| *s > 0.0005 * self.seconds)
                .map(|(p, s)| format!("{} {:.0} %", p.name(), 100.0 * s / self.seconds))
                .collect();
            let _ = writeln!(
                out,
                "{:<name_width$}  on a core {:.0} % of the time: {}",
                summary.name,
                100.0 * total / self.seconds,
                parts.join(", "),
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keeps the thread busy until it has had `seconds` on a core (by its own clock where
    /// there is one), so that a loaded machine stretches the spin instead of shortening it.
    fn spin(seconds: f64) {
        let clock = ThreadClock::of_current_thread();
        let now = || {
            clock
                .and_then(ThreadClock::seconds)
                .unwrap_or_else(|| START.with(|s| s.elapsed().as_secs_f64()))
        };
        let start = now();
        let mut x = 0u64;
        while now() - start < seconds {
            x = std::hint::black_box(x.wrapping_add(1));
        }
    }

    thread_local! {
        static START: Instant = Instant::now();
    }

    /// The time line of `work` run on a pool of one thread, read every half millisecond.
    fn record_on_a_one_thread_pool(work: impl FnOnce() + Send) -> Timeline {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| record(Duration::from_micros(500), work).1)
    }

    #[test]
    fn a_thread_is_drawn_in_the_phase_it_marks_and_blank_when_it_sleeps() {
        let timeline = record_on_a_one_thread_pool(|| {
            {
                let _phase = enter(Phase::Simulation);
                spin(0.06);
            }
            std::thread::sleep(Duration::from_millis(60));
            let _phase = enter(Phase::Ppo);
            spin(0.06);
        });
        assert_eq!(timeline.tracks.len(), 1, "{:?}", timeline.tracks);
        let text = timeline.render(18);
        let row = text
            .lines()
            .find(|l| l.starts_with("trainer (pool thread 0)"))
            .unwrap();
        // Upper case: on a core for most of a column, which a loaded machine may not give.
        let row = row[row.find('|').unwrap() + 1..row.rfind('|').unwrap()].to_ascii_uppercase();
        // Simulation, then asleep (at least a column: 60 ms of at most 18 × 30), then PPO.
        assert!(row.starts_with('S') && row.ends_with('P'), "{text}");
        let (last_s, first_p) = (row.rfind('S').unwrap(), row.find('P').unwrap());
        assert!(last_s < first_p, "{text}");
        assert!(row[last_s..first_p].contains(' '), "{text}");
        if cfg!(target_os = "linux") {
            let summary = &timeline.summaries()[0];
            let of = |phase: Phase| summary.busy_s[phase as usize].1;
            // 60 ms each on a core, less a reading's worth at either end.
            assert!(of(Phase::Simulation) > 0.05, "{summary:?}");
            assert!(of(Phase::Ppo) > 0.05, "{summary:?}");
            // Asleep for a third of the time: well under the whole of it on a core.
            assert!(
                summary.total_busy_s() < 0.85 * timeline.seconds,
                "{summary:?}"
            );
        }
    }

    #[test]
    fn phases_nest_and_threads_outside_a_recording_mark_nothing() {
        // Not recorded: no slot, nothing to restore.
        let guard = enter(Phase::Disc);
        assert!(guard.previous.is_none());
        drop(guard);
        let registry = Arc::new(Registry {
            slots: Mutex::new(Vec::new()),
        });
        let registration = registry.join("test".into());
        let read = || {
            SLOT.with(|s| {
                Phase::from_u8(s.borrow().as_ref().unwrap().1.phase.load(Ordering::Relaxed))
            })
        };
        {
            let _outer = enter(Phase::Trainer);
            {
                let _inner = enter(Phase::Inference);
                assert_eq!(read(), Phase::Inference);
            }
            assert_eq!(read(), Phase::Trainer);
        }
        assert_eq!(read(), Phase::None);
        let slot = Arc::clone(&registry.slots.lock().unwrap()[0]);
        drop(registration);
        assert!(slot.gone.load(Ordering::Acquire));
        assert!(current_registry().is_none());
    }

    #[test]
    fn a_thread_started_inside_the_recording_gets_a_track_of_its_own() {
        let timeline = record_on_a_one_thread_pool(|| {
            let registry = current_registry().expect("the caller is recorded");
            std::thread::scope(|s| {
                s.spawn(move || {
                    let _joined = registry.join("rollout worker 1".into());
                    let _phase = enter(Phase::Wait);
                    spin(0.03);
                });
            });
        });
        let names: Vec<&str> = timeline.tracks.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["trainer (pool thread 0)", "rollout worker 1"]);
        let worker = &timeline.summaries()[1];
        if cfg!(target_os = "linux") {
            assert!(worker.busy_s[Phase::Wait as usize].1 > 0.01, "{worker:?}");
        }
        let text = timeline.render(20);
        let row = text
            .lines()
            .find(|l| l.starts_with("rollout worker 1 "))
            .unwrap();
        // Drawn waiting, and in nothing else: blank where a loaded machine kept it off a core.
        let row = row[row.find('|').unwrap() + 1..row.rfind('|').unwrap()].to_ascii_uppercase();
        assert!(row.contains('W'), "{text}");
        assert!(row.chars().all(|c| c == 'W' || c == ' '), "{text}");
    }
}
