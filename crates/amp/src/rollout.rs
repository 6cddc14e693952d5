//! The rollout: `steps_per_env` steps of every environment with the policy's actions.
//!
//! With two threads and an environment that splits ([`VecEnv::split_mut`]), two workers
//! each run the policy on their half of the environments and step it, for the whole rollout.
//! Handing every step to a pool and every small product to a join wakes a sleeping thread each
//! time, which left the second core idle for much of the rollout. A worker done with its own
//! half's environments steps those of the other's it has not reached yet, so neither waits for
//! a half that is slower this step (more contacts, a reset) or on a slower core. The workers
//! meet twice a step at a spinning barrier, for the one thing that couples the halves: the
//! observation normaliser takes every environment's new observation before the policy sees the
//! next ones.
//! The policy's rows do not depend on the batch they are computed in (from two rows a half,
//! `tests/matmul.rs`), the action noise is drawn up front in the order one thread draws it,
//! and the episode bookkeeping is done afterwards in step order, so both ways give the same
//! rollout bit for bit.

use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use crate::cpu_time::process_cpu_seconds;
use crate::env::{Done, StepBuffers, VecEnv, VecEnvPart};
use crate::nets::InferenceMlp;
use crate::normalizer::Normalizer;
use crate::ppo::log_prob_of_noise;
use crate::timeline::{self, Phase};
use crate::trainer::{Dims, TrainError};

/// The networks and the action distribution the rollout acts with.
pub(crate) struct Policy<'a> {
    pub actor: &'a InferenceMlp,
    pub critic: &'a InferenceMlp,
    pub std: &'a [f32],
    pub log_std: &'a [f32],
}

/// What the rollout leaves, time-major (`[steps, num_envs]` rows).
pub(crate) struct Rollout {
    /// `[rows, obs_dim]`, normalised as the policy saw them.
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    pub task: Vec<f32>,
    pub dones: Vec<Done>,
    pub amp_obs: Vec<f32>,
    /// `[rows, extra_metrics]`.
    pub extra: Vec<f32>,
    /// Time-outs in row order: the row and its raw terminal observation.
    pub timeouts: Vec<(usize, Vec<f32>)>,
    pub times: PhaseTimes,
}

/// Wall and CPU (all threads) seconds of the rollout's inference and simulation.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PhaseTimes {
    pub sim: f64,
    pub inference: f64,
    pub cpu_sim: f64,
    pub cpu_inference: f64,
}

impl Rollout {
    fn new(dims: &Dims, steps: usize) -> Self {
        let rows = dims.num_envs * steps;
        Rollout {
            obs: vec![0.0; rows * dims.obs_dim],
            actions: vec![0.0; rows * dims.action_dim],
            log_probs: vec![0.0; rows],
            values: vec![0.0; rows],
            task: vec![0.0; rows],
            dones: vec![Done::Running; rows],
            amp_obs: vec![0.0; rows * dims.amp_obs_dim],
            extra: vec![0.0; rows * dims.extra_metrics.len()],
            timeouts: Vec::new(),
            times: PhaseTimes::default(),
        }
    }
}

/// One worker's rows of one step of every time-major buffer.
struct StepRows<'a> {
    obs: &'a mut [f32],
    actions: &'a mut [f32],
    log_probs: &'a mut [f32],
    values: &'a mut [f32],
    task: &'a mut [f32],
    dones: &'a mut [Done],
    amp_obs: &'a mut [f32],
    extra: &'a mut [f32],
}

/// Every step of `buf` (`width` values a row, `n` rows a step) split at row `mid`.
fn split_steps<T>(buf: &mut [T], n: usize, width: usize, mid: usize) -> [Vec<&mut [T]>; 2] {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    if width > 0 {
        for step in buf.chunks_exact_mut(n * width) {
            let (lo, hi) = step.split_at_mut(mid * width);
            a.push(lo);
            b.push(hi);
        }
    }
    [a, b]
}

/// One worker's rows of every step, buffer by buffer, into rows step by step.
#[allow(clippy::too_many_arguments)]
fn assemble<'a>(
    obs: Vec<&'a mut [f32]>,
    actions: Vec<&'a mut [f32]>,
    log_probs: Vec<&'a mut [f32]>,
    values: Vec<&'a mut [f32]>,
    task: Vec<&'a mut [f32]>,
    dones: Vec<&'a mut [Done]>,
    amp: Vec<&'a mut [f32]>,
    extra: Vec<&'a mut [f32]>,
) -> Vec<StepRows<'a>> {
    let mut extra = extra.into_iter();
    obs.into_iter()
        .zip(actions)
        .zip(log_probs)
        .zip(values)
        .zip(task)
        .zip(dones)
        .zip(amp)
        .map(
            |((((((obs, actions), log_probs), values), task), dones), amp_obs)| StepRows {
                obs,
                actions,
                log_probs,
                values,
                task,
                dones,
                amp_obs,
                extra: extra.next().unwrap_or_default(),
            },
        )
        .collect()
}

impl Rollout {
    /// Each step's rows `[0, mid)` and `[mid, num_envs)`, in step order.
    fn rows(&mut self, dims: &Dims, mid: usize) -> [Vec<StepRows<'_>>; 2] {
        let n = dims.num_envs;
        let [obs_a, obs_b] = split_steps(&mut self.obs, n, dims.obs_dim, mid);
        let [act_a, act_b] = split_steps(&mut self.actions, n, dims.action_dim, mid);
        let [lp_a, lp_b] = split_steps(&mut self.log_probs, n, 1, mid);
        let [val_a, val_b] = split_steps(&mut self.values, n, 1, mid);
        let [task_a, task_b] = split_steps(&mut self.task, n, 1, mid);
        let [done_a, done_b] = split_steps(&mut self.dones, n, 1, mid);
        let [amp_a, amp_b] = split_steps(&mut self.amp_obs, n, dims.amp_obs_dim, mid);
        let [ext_a, ext_b] = split_steps(&mut self.extra, n, dims.extra_metrics.len(), mid);
        let a = assemble(obs_a, act_a, lp_a, val_a, task_a, done_a, amp_a, ext_a);
        let b = assemble(obs_b, act_b, lp_b, val_b, task_b, done_b, amp_b, ext_b);
        [a, b]
    }
}

/// The policy on `rows.obs` (normalised): the actions `μ + σ·noise`, their log-densities and
/// the values, into `rows`; with `own_core`, every product on this thread (a worker's).
fn act(policy: &Policy<'_>, noise: &[f32], rows: &mut StepRows<'_>, own_core: bool) {
    let m = rows.values.len();
    let x: &[f32] = rows.obs;
    let (mean, value) = if own_core {
        let mean = policy.actor.forward_host_here(x, m);
        (mean, policy.critic.forward_host_here(x, m))
    } else {
        (
            policy.actor.forward_host(x, m),
            policy.critic.forward_host(x, m),
        )
    };
    let action_dim = policy.std.len();
    for e in 0..m {
        let row = e * action_dim..(e + 1) * action_dim;
        for (j, i) in row.clone().enumerate() {
            rows.actions[i] = mean[i] + policy.std[j] * noise[i];
        }
        rows.log_probs[e] = log_prob_of_noise(&noise[row], policy.log_std);
    }
    rows.values.copy_from_slice(&value);
}

/// Copies a step's outputs for environments `at..` of the worker's rows (all of them, or one
/// part's) and notes their time-outs (`first_row`: the time-major row of the first of them).
fn collect(
    b: &StepBuffers,
    rows: &mut StepRows<'_>,
    at: usize,
    first_row: usize,
    out: &mut Vec<(usize, Vec<f32>)>,
) {
    let count = b.done.len();
    fn put<T: Copy>(into: &mut [T], at: usize, from: &[T], count: usize) {
        let width = from.len() / count.max(1);
        into[at * width..at * width + from.len()].copy_from_slice(from);
    }
    put(rows.task, at, &b.task_reward, count);
    put(rows.dones, at, &b.done, count);
    put(rows.amp_obs, at, &b.amp_obs, count);
    put(rows.extra, at, &b.extra, count);
    let obs_dim = b.obs.len() / count.max(1);
    for (e, done) in b.done.iter().enumerate() {
        if *done == Done::TimeOut {
            out.push((
                first_row + e,
                b.terminal_obs[e * obs_dim..(e + 1) * obs_dim].to_vec(),
            ));
        }
    }
}

/// Refuses step buffers of the wrong sizes (for `n` environments) or with non-finite
/// values; `first_env` is the index of their first environment, for the message.
fn check_step_buffers(
    b: &StepBuffers,
    dims: &Dims,
    n: usize,
    first_env: usize,
) -> Result<(), TrainError> {
    for (what, got, expected) in [
        ("obs buffer", b.obs.len(), n * dims.obs_dim),
        (
            "terminal_obs buffer",
            b.terminal_obs.len(),
            n * dims.obs_dim,
        ),
        ("task_reward buffer", b.task_reward.len(), n),
        ("done buffer", b.done.len(), n),
        ("amp_obs buffer", b.amp_obs.len(), n * dims.amp_obs_dim),
        ("extra buffer", b.extra.len(), n * dims.extra_metrics.len()),
    ] {
        if got != expected {
            return Err(TrainError::Shape {
                what,
                expected: format!("{expected} values"),
                got: format!("{got} values"),
            });
        }
    }
    let first_bad = |what: &'static str, xs: &[f32], dim: usize| {
        xs.iter()
            .position(|x| !x.is_finite())
            .map(|i| TrainError::NonFinite {
                what,
                env: first_env + i / dim.max(1),
                value: xs[i],
            })
    };
    let checks = [
        first_bad("observation", &b.obs, dims.obs_dim),
        first_bad("task reward", &b.task_reward, 1),
        first_bad("AMP observation", &b.amp_obs, dims.amp_obs_dim),
    ];
    if let Some(e) = checks.into_iter().flatten().next() {
        return Err(e);
    }
    for (e, done) in b.done.iter().enumerate() {
        let terminal = &b.terminal_obs[e * dims.obs_dim..(e + 1) * dims.obs_dim];
        if *done == Done::TimeOut
            && let Some(&value) = terminal.iter().find(|x| !x.is_finite())
        {
            return Err(TrainError::NonFinite {
                what: "terminal observation",
                env: first_env + e,
                value,
            });
        }
    }
    Ok(())
}

/// Folds newly arrived observations into the running statistics (until `max_samples`), before
/// the policy sees them, so stored observations and the log-probs taken with them agree.
pub(crate) fn observe(norm: &mut Normalizer, max_samples: Option<u64>, obs: &[f32]) {
    if max_samples.is_none_or(|max| norm.count() < max as f64) {
        norm.update(obs);
    }
}

/// The environments' state the rollout carries from step to step.
pub(crate) struct Carry<'a> {
    /// The current raw observations, `[num_envs, obs_dim]`.
    pub obs: &'a mut Vec<f32>,
    pub obs_norm: &'a mut Normalizer,
    pub normalizer_max_samples: Option<u64>,
    /// Buffers of the whole environment, for the one-thread path.
    pub step_buffers: &'a mut StepBuffers,
}

/// Runs the rollout on one thread or, when the environment splits and two threads are there,
/// on two.
pub(crate) fn rollout<E: VecEnv>(
    env: &mut E,
    policy: &Policy<'_>,
    noise: &[f32],
    carry: Carry<'_>,
    dims: &Dims,
    steps: usize,
) -> Result<Rollout, TrainError> {
    let n = dims.num_envs;
    let mut out = Rollout::new(dims, steps);
    if rayon::current_num_threads() >= 2
        && n >= 4
        && let Some(parts) = env.split_mut()
    {
        let sizes: Vec<usize> = parts.iter().map(|p| p.num_envs()).collect();
        let covered: usize = sizes.iter().sum();
        if covered != n {
            return Err(TrainError::Shape {
                what: "environment parts",
                expected: format!("{n} environments in all"),
                got: format!("{covered}"),
            });
        }
        if let Some(split) = halfway(&sizes, n) {
            two_workers(parts, split, policy, noise, carry, dims, &mut out)?;
            return Ok(out);
        }
        // Parts too coarse to halve (fewer than two environments on a side): step the whole.
        drop(parts);
    }
    one_thread(env, policy, noise, carry, dims, &mut out)?;
    Ok(out)
}

fn one_thread<E: VecEnv>(
    env: &mut E,
    policy: &Policy<'_>,
    noise: &[f32],
    carry: Carry<'_>,
    dims: &Dims,
    out: &mut Rollout,
) -> Result<(), TrainError> {
    let n = dims.num_envs;
    let action_dim = dims.action_dim;
    let mut timeouts = Vec::new();
    let mut times = PhaseTimes::default();
    let [rows, _] = out.rows(dims, n);
    for (step, mut rows) in rows.into_iter().enumerate() {
        let t = Instant::now();
        let cpu = process_cpu_seconds();
        let phase = timeline::enter(Phase::Inference);
        rows.obs.copy_from_slice(carry.obs);
        carry.obs_norm.normalize_in_place(rows.obs);
        let noise = &noise[step * n * action_dim..(step + 1) * n * action_dim];
        act(policy, noise, &mut rows, false);
        drop(phase);
        times.inference += t.elapsed().as_secs_f64();
        let cpu_stepping = process_cpu_seconds();
        times.cpu_inference += cpu_stepping - cpu;

        let t = Instant::now();
        let phase = timeline::enter(Phase::Simulation);
        env.step(rows.actions, carry.step_buffers)?;
        drop(phase);
        times.sim += t.elapsed().as_secs_f64();
        times.cpu_sim += process_cpu_seconds() - cpu_stepping;
        check_step_buffers(carry.step_buffers, dims, n, 0)?;
        collect(carry.step_buffers, &mut rows, 0, step * n, &mut timeouts);
        carry.obs.copy_from_slice(&carry.step_buffers.obs);
        observe(carry.obs_norm, carry.normalizer_max_samples, carry.obs);
    }
    out.timeouts = timeouts;
    out.times = times;
    Ok(())
}

/// A barrier for two threads that spins instead of sleeping (the waits are short, and waking
/// a sleeping thread is what the two workers are there to avoid), yielding the core after a
/// long wait; either side can call the meeting off, and then every wait returns `false`.
struct SpinBarrier {
    arrived: AtomicUsize,
    generation: AtomicUsize,
    aborted: AtomicBool,
}

impl SpinBarrier {
    fn new() -> Self {
        SpinBarrier {
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            aborted: AtomicBool::new(false),
        }
    }

    /// Waits for the other side; `false` when the meeting was called off.
    fn wait(&self) -> bool {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) == 1 {
            self.arrived.store(0, Ordering::Release);
            self.generation.fetch_add(1, Ordering::AcqRel);
            return !self.aborted.load(Ordering::Acquire);
        }
        self.spin_until(|| self.generation.load(Ordering::Acquire) != generation)
    }

    /// Spins until `done()`; `false` when the meeting was called off first (or meanwhile).
    fn spin_until(&self, done: impl Fn() -> bool) -> bool {
        let mut spins = 0u32;
        while !done() {
            if self.aborted.load(Ordering::Acquire) {
                return false;
            }
            // A long wait means the other side is not running (more threads than cores):
            // give it the core.
            spins = spins.saturating_add(1);
            if spins > 1 << 14 {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        !self.aborted.load(Ordering::Acquire)
    }

    fn abort(&self) {
        self.aborted.store(true, Ordering::Release);
    }
}

/// What the workers share between their barriers: every environment's current raw
/// observation and the normaliser.
struct Shared<'a> {
    obs: &'a mut Vec<f32>,
    obs_norm: &'a mut Normalizer,
}

/// A part of the environments with its step's actions and results, stepped by whichever
/// worker claims it.
struct Slot<'a> {
    part: Box<dyn VecEnvPart + 'a>,
    actions: Vec<f32>,
    out: StepBuffers,
}

/// One worker's half of the parts: the ones it acts for, and the counter both workers claim
/// them by.
struct Half {
    /// Indices of its parts in the slots.
    parts: Range<usize>,
    /// Its environments.
    envs: Range<usize>,
    /// Parts claimed this step (past the end once all are).
    claimed: AtomicUsize,
    /// Steps whose actions are in the half's slots.
    published: AtomicUsize,
}

/// Everything the two workers share.
struct Meeting<'a, 'b> {
    slots: Vec<Mutex<Slot<'a>>>,
    /// The first environment of every part.
    starts: Vec<usize>,
    halves: [Half; 2],
    shared: Mutex<Shared<'b>>,
    barrier: SpinBarrier,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The part boundary nearest the middle with at least two environments on either side (one
/// row alone takes gemm's vector path, whose results differ from a batch's rows), or `None`.
fn halfway(sizes: &[usize], n: usize) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start = 0;
    for (i, size) in sizes.iter().enumerate() {
        start += size;
        if start >= 2
            && start + 2 <= n
            && best.is_none_or(|(_, b)| start.abs_diff(n / 2) < b.abs_diff(n / 2))
        {
            best = Some((i + 1, start));
        }
    }
    best
}

/// The rollout on two workers: each acts for its half of the parts, then both step parts
/// (their own half first, then whatever of the other's is left once its actions are there),
/// so a half whose environments are slower this step, or a core that is, holds neither up.
fn two_workers(
    parts: Vec<Box<dyn VecEnvPart + '_>>,
    split: (usize, usize),
    policy: &Policy<'_>,
    noise: &[f32],
    carry: Carry<'_>,
    dims: &Dims,
    out: &mut Rollout,
) -> Result<(), TrainError> {
    let (split_part, mid) = split;
    let n = dims.num_envs;
    let mut starts = Vec::with_capacity(parts.len());
    let mut start = 0;
    let slots = parts
        .into_iter()
        .map(|part| {
            let size = part.num_envs();
            starts.push(start);
            start += size;
            let extra = dims.extra_metrics.len();
            Mutex::new(Slot {
                actions: vec![0.0; size * dims.action_dim],
                out: StepBuffers::with_sizes(size, dims.obs_dim, dims.amp_obs_dim, extra),
                part,
            })
        })
        .collect::<Vec<_>>();
    let half = |parts: Range<usize>, envs: Range<usize>| Half {
        parts,
        envs,
        claimed: AtomicUsize::new(0),
        published: AtomicUsize::new(0),
    };
    let meeting = Meeting {
        halves: [
            half(0..split_part, 0..mid),
            half(split_part..slots.len(), mid..n),
        ],
        slots,
        starts,
        shared: Mutex::new(Shared {
            obs: carry.obs,
            obs_norm: carry.obs_norm,
        }),
        barrier: SpinBarrier::new(),
    };
    let [rows_a, rows_b] = out.rows(dims, mid);
    // The first half's worker on this thread, the second's on a thread of its own: a rayon
    // join does not promise that both sides run at once, and each waits for the other.
    let (first, second) = std::thread::scope(|scope| {
        let worker = |half, rows, leader| Worker {
            half,
            rows,
            leader,
            policy,
            noise,
            dims,
            meeting: &meeting,
            max_samples: carry.normalizer_max_samples,
        };
        let second = worker(1, rows_b, false);
        let recording = timeline::current_registry();
        let second = scope.spawn(move || {
            let _recorded = recording.map(|r| r.join("rollout worker 1".into()));
            second.run()
        });
        let first = worker(0, rows_a, true).run();
        (first, second.join())
    });
    let second = second.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
    // The worker that failed says why; the other only saw the meeting called off.
    let (first, second) = match (first, second) {
        (Ok(first), Ok(second)) => (first, second),
        (Err(Stop::Failed(e)), _) | (_, Err(Stop::Failed(e))) => return Err(e),
        _ => unreachable!("a meeting is called off only by a worker that failed"),
    };
    out.timeouts = first.timeouts;
    out.timeouts.extend(second.timeouts);
    out.timeouts.sort_by_key(|(row, _)| *row);
    // The first worker's clock: its CPU readings take in both threads.
    out.times = first.times;
    Ok(())
}

/// One worker: the half it acts for, and its rows.
struct Worker<'a, 'b, 'm> {
    /// 0 or 1, its half in the meeting.
    half: usize,
    rows: Vec<StepRows<'b>>,
    /// Whether this worker updates the normaliser between steps (its times are the ones
    /// reported).
    leader: bool,
    policy: &'b Policy<'b>,
    noise: &'b [f32],
    dims: &'b Dims,
    meeting: &'m Meeting<'a, 'b>,
    max_samples: Option<u64>,
}

/// What a worker reports.
struct WorkerReport {
    timeouts: Vec<(usize, Vec<f32>)>,
    times: PhaseTimes,
}

/// Why a worker stopped before the end.
enum Stop {
    /// Its environments or their buffers failed.
    Failed(TrainError),
    /// The other worker failed.
    CalledOff,
}

impl From<TrainError> for Stop {
    fn from(e: TrainError) -> Self {
        Stop::Failed(e)
    }
}

impl From<crate::env::EnvError> for Stop {
    fn from(e: crate::env::EnvError) -> Self {
        Stop::Failed(e.into())
    }
}

impl Worker<'_, '_, '_> {
    /// The barrier, marked as waiting on the time line.
    fn wait(&self) -> bool {
        let _phase = timeline::enter(Phase::Wait);
        self.meeting.barrier.wait()
    }

    fn run(self) -> Result<WorkerReport, Stop> {
        let meeting = self.meeting;
        let result = self.steps();
        if result.is_err() {
            meeting.barrier.abort();
        }
        result
    }

    /// Steps the parts of `half` no worker has claimed yet this step, checking each one's
    /// buffers.
    fn step_unclaimed(&self, half: &Half) -> Result<(), Stop> {
        loop {
            let k = half.claimed.fetch_add(1, Ordering::Relaxed);
            let Some(p) = half.parts.clone().nth(k) else {
                return Ok(());
            };
            let mut slot = lock(&self.meeting.slots[p]);
            let Slot { part, actions, out } = &mut *slot;
            part.step(actions, out)?;
            let size = part.num_envs();
            check_step_buffers(out, self.dims, size, self.meeting.starts[p])?;
        }
    }

    fn steps(mut self) -> Result<WorkerReport, Stop> {
        let meeting = self.meeting;
        let dims = self.dims;
        let (n, obs_dim, action_dim) = (dims.num_envs, dims.obs_dim, dims.action_dim);
        let (mine, theirs) = (&meeting.halves[self.half], &meeting.halves[1 - self.half]);
        let (lo, hi) = (mine.envs.start, mine.envs.end);
        let mut report = WorkerReport {
            timeouts: Vec::new(),
            times: PhaseTimes::default(),
        };
        for (step, mut rows) in std::mem::take(&mut self.rows).into_iter().enumerate() {
            let t = Instant::now();
            let cpu = process_cpu_seconds();
            let phase = timeline::enter(Phase::Inference);
            {
                let shared = lock(&meeting.shared);
                rows.obs
                    .copy_from_slice(&shared.obs[lo * obs_dim..hi * obs_dim]);
                shared.obs_norm.normalize_in_place(rows.obs);
            }
            let base = step * n;
            let noise = &self.noise[(base + lo) * action_dim..(base + hi) * action_dim];
            act(self.policy, noise, &mut rows, true);
            for p in mine.parts.clone() {
                let mut slot = lock(&meeting.slots[p]);
                let at = (meeting.starts[p] - lo) * action_dim;
                let len = slot.actions.len();
                slot.actions.copy_from_slice(&rows.actions[at..at + len]);
            }
            mine.published.store(step + 1, Ordering::Release);
            drop(phase);
            report.times.inference += t.elapsed().as_secs_f64();
            let cpu_stepping = process_cpu_seconds();
            report.times.cpu_inference += cpu_stepping - cpu;

            let t = Instant::now();
            let phase = timeline::enter(Phase::Simulation);
            self.step_unclaimed(mine)?;
            // The other's actions come a moment after this worker's (the same inference on as
            // many rows); waiting for them costs nothing the barrier would not.
            let published = {
                let _phase = timeline::enter(Phase::Wait);
                meeting
                    .barrier
                    .spin_until(|| theirs.published.load(Ordering::Acquire) > step)
            };
            if !published {
                return Err(Stop::CalledOff);
            }
            self.step_unclaimed(theirs)?;
            drop(phase);
            // Every part stepped; the normaliser takes all the new observations, then both
            // workers act on them.
            if !self.wait() {
                return Err(Stop::CalledOff);
            }
            if self.leader {
                let _phase = timeline::enter(Phase::Normaliser);
                let mut shared = lock(&meeting.shared);
                let Shared { obs, obs_norm } = &mut *shared;
                for (slot, &start) in meeting.slots.iter().zip(&meeting.starts) {
                    let slot = lock(slot);
                    let rows = start * obs_dim..start * obs_dim + slot.out.obs.len();
                    obs[rows].copy_from_slice(&slot.out.obs);
                }
                observe(obs_norm, self.max_samples, obs);
                for half in &meeting.halves {
                    half.claimed.store(0, Ordering::Relaxed);
                }
            }
            if !self.wait() {
                return Err(Stop::CalledOff);
            }
            let phase = timeline::enter(Phase::Simulation);
            for p in mine.parts.clone() {
                let start = meeting.starts[p];
                let slot = lock(&meeting.slots[p]);
                collect(
                    &slot.out,
                    &mut rows,
                    start - lo,
                    base + start,
                    &mut report.timeouts,
                );
            }
            drop(phase);
            report.times.sim += t.elapsed().as_secs_f64();
            report.times.cpu_sim += process_cpu_seconds() - cpu_stepping;
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;

    use std::sync::Arc;

    use super::*;
    use crate::env::EnvError;
    use crate::nets::Mlp;
    use crate::rng::seeded;

    /// Environments whose state is a number per environment that the actions push around;
    /// environment `fail_env` fails at step `fail_at`. They split into parts of 1 and 2
    /// environments in turn; with `slow_first` the first `slow_first` environments' parts take
    /// 5 ms a step, and every part notes the thread that stepped it.
    struct Counters {
        state: Vec<f32>,
        steps: usize,
        fail: Option<(usize, usize)>,
        slow_first: usize,
        stepped_by: Arc<Mutex<Vec<(usize, std::thread::ThreadId)>>>,
    }

    struct CounterPart<'a> {
        state: &'a mut [f32],
        first: usize,
        steps: usize,
        fail: Option<(usize, usize)>,
        slow: bool,
        stepped_by: Arc<Mutex<Vec<(usize, std::thread::ThreadId)>>>,
    }

    fn step_counters(
        state: &mut [f32],
        first: usize,
        steps: &mut usize,
        fail: Option<(usize, usize)>,
        actions: &[f32],
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        for (i, s) in state.iter_mut().enumerate() {
            if fail == Some((first + i, *steps)) {
                return Err(EnvError::other(format!("environment {} broke", first + i)));
            }
            let before = *s;
            *s += actions[2 * i] - 0.5 * actions[2 * i + 1];
            let done = if s.abs() > 0.6 {
                *s = 0.0;
                Done::Failure
            } else {
                Done::Running
            };
            out.obs[3 * i..3 * i + 3].copy_from_slice(&[*s, s.sin(), 1.0]);
            out.terminal_obs[3 * i..3 * i + 3].copy_from_slice(&[*s, 0.0, 0.0]);
            out.task_reward[i] = -s.abs();
            out.done[i] = done;
            out.amp_obs[2 * i..2 * i + 2].copy_from_slice(&[before, *s]);
        }
        *steps += 1;
        Ok(())
    }

    impl VecEnv for Counters {
        fn num_envs(&self) -> usize {
            self.state.len()
        }
        fn obs_dim(&self) -> usize {
            3
        }
        fn action_dim(&self) -> usize {
            2
        }
        fn amp_obs_dim(&self) -> usize {
            2
        }
        fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
            obs.fill(0.0);
            Ok(())
        }
        fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
            step_counters(&mut self.state, 0, &mut self.steps, self.fail, actions, out)
        }
        fn split_mut(&mut self) -> Option<Vec<Box<dyn VecEnvPart + '_>>> {
            let mut parts: Vec<Box<dyn VecEnvPart + '_>> = Vec::new();
            let mut rest = &mut self.state[..];
            let mut first = 0;
            while !rest.is_empty() {
                let size = (1 + parts.len() % 2).min(rest.len());
                let (state, others) = rest.split_at_mut(size);
                parts.push(Box::new(CounterPart {
                    state,
                    first,
                    steps: self.steps,
                    fail: self.fail,
                    slow: first < self.slow_first,
                    stepped_by: Arc::clone(&self.stepped_by),
                }));
                first += size;
                rest = others;
            }
            Some(parts)
        }
    }

    impl VecEnvPart for CounterPart<'_> {
        fn num_envs(&self) -> usize {
            self.state.len()
        }
        fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
            if self.slow {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            lock(&self.stepped_by).push((self.first, std::thread::current().id()));
            step_counters(
                self.state,
                self.first,
                &mut self.steps,
                self.fail,
                actions,
                out,
            )
        }
    }

    /// A rollout of 6 environments for 5 steps on a pool of `threads`.
    fn roll(threads: usize, fail: Option<(usize, usize)>) -> Result<Rollout, TrainError> {
        roll_with(threads, fail, 0).0
    }

    /// As `roll`, with the first `slow_first` environments slow; also which parts (by their
    /// first environment) the calling thread stepped.
    fn roll_with(
        threads: usize,
        fail: Option<(usize, usize)>,
        slow_first: usize,
    ) -> (Result<Rollout, TrainError>, Vec<usize>) {
        let device = Device::flex();
        let actor = Mlp::new(3, &[8], 2, 0.5, &mut seeded(1), &device);
        let critic = Mlp::new(3, &[8], 1, 0.5, &mut seeded(2), &device);
        let (actor, critic) = (InferenceMlp::new(&actor), InferenceMlp::new(&critic));
        let (std, log_std) = (vec![0.5f32; 2], vec![0.5f32.ln(); 2]);
        let policy = Policy {
            actor: &actor,
            critic: &critic,
            std: &std,
            log_std: &log_std,
        };
        let stepped_by = Arc::new(Mutex::new(Vec::new()));
        let mut env = Counters {
            state: vec![0.0; 6],
            steps: 0,
            fail,
            slow_first,
            stepped_by: Arc::clone(&stepped_by),
        };
        let dims = Dims::of(&env);
        let steps = 5;
        let noise: Vec<f32> = (0..6 * 2 * steps)
            .map(|i| (i as f32 * 0.37).sin())
            .collect();
        let mut obs = vec![0.1f32; 6 * 3];
        let mut obs_norm = Normalizer::new(3, 5.0);
        obs_norm.update(&obs);
        let mut step_buffers = StepBuffers::new(&env);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (result, caller) = pool.install(|| {
            let carry = Carry {
                obs: &mut obs,
                obs_norm: &mut obs_norm,
                normalizer_max_samples: None,
                step_buffers: &mut step_buffers,
            };
            let result = rollout(&mut env, &policy, &noise, carry, &dims, steps);
            (result, std::thread::current().id())
        });
        let by_caller = lock(&stepped_by)
            .iter()
            .filter(|(_, thread)| *thread == caller)
            .map(|(first, _)| *first)
            .collect();
        (result, by_caller)
    }

    #[test]
    fn two_workers_roll_out_what_one_thread_does() {
        let (one, two) = (roll(1, None).unwrap(), roll(2, None).unwrap());
        assert!(one.obs == two.obs && one.actions == two.actions);
        assert!(one.values == two.values && one.log_probs == two.log_probs);
        assert!(one.task == two.task && one.dones == two.dones && one.amp_obs == two.amp_obs);
        assert!(one.dones.contains(&Done::Failure), "no episode ended");
    }

    #[test]
    fn the_worker_done_first_steps_what_is_left_of_the_other_half() {
        // Parts of 1, 2, 1, 2 environments: the halves are [0, 3) and [3, 6), and this
        // thread's worker acts for the first. With the first half slow, the other worker
        // finishes its own half and takes parts of the first; the rollout stays the same.
        let one = roll(1, None).unwrap();
        let (two, by_caller) = roll_with(2, None, 3);
        let two = two.unwrap();
        assert!(one.obs == two.obs && one.actions == two.actions);
        assert!(one.task == two.task && one.dones == two.dones && one.amp_obs == two.amp_obs);
        let first_half_steps = 2 * 5;
        let by_caller_in_first_half = by_caller.iter().filter(|&&f| f < 3).count();
        assert!(
            by_caller_in_first_half < first_half_steps,
            "the other worker never helped: {by_caller:?}"
        );
    }

    #[test]
    fn a_failing_half_stops_both_and_says_why() {
        for env in [1, 4] {
            let err = roll(2, Some((env, 2))).err().expect("the rollout fails");
            assert_eq!(
                err.to_string(),
                format!("environment: environment {env} broke")
            );
        }
    }
}
