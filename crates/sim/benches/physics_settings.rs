//! MuJoCo's solver and pipeline options for the humanoid: what each costs against how well the
//! reference PD targets track. Not a criterion bench: it interleaves every setting with today's
//! (the model's own options) and prints ratios measured in one run.
//!
//! ```text
//! STRIDE_DEEPMIMIC_DATA=/path/to/deepmimic nice -n 10 cargo bench -p sim --bench physics_settings
//! ```
//!
//! `STRIDE_BENCH_ROUNDS` (default 15) sets how many interleaved timing rounds run;
//! `STRIDE_BENCH_ONLY` (a comma-separated list of setting names) limits the run to those
//! settings. Each setting changes what its name says in the model's `mjOption` at run time, on
//! top of the model's own options ("today"); for each:
//!
//! * `env ×`: speed of [`sim::Env::step`] (1 thread, 4 physics steps, observations, reward)
//!   on walk and run from reference-state starts (the same starts for both settings of a
//!   pair), the clip's hinge angles as PD targets, falls reset: today's time over this
//!   setting's (above 1: faster), median over rounds, with the quartiles. Each round times
//!   today's block right before this setting's (A B A C …, and B A in every other round), so
//!   that load drift cancels; times are the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), so
//!   time lost to other processes on a busy machine does not count.
//! * `mj ×`: the same ratio for `mj_step` alone, 4 steps from each of a fixed set of states
//!   recorded from today's walk and run tracking (controls held); `iter`: the mean solver
//!   iterations per `mj_step` there; `Δqacc`: how far `mj_forward`'s accelerations at those
//!   states are from today's (|Δqacc| / |qacc|: mean and 95th percentile over states).
//! * tracking, per clip: from 24 start times spread over the clip, the reference targets drive
//!   the PD (as `track_reference` in tests/env.rs): `err` is the mean pose error (rad) over the
//!   first 15 (walk) or 8 (run) policy steps, as the tests check, with its difference from
//!   today in percent; `fall` counts starts that fell within those steps; `surv` is the mean
//!   number of policy steps before the fall (at most 90); `bad` counts states that went
//!   non-finite or that MuJoCo flagged as unstable, in tracking and timing together.

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::Arc;

use sim::env::env_rng;
use sim::mujoco_rs::prelude::*;
use sim::{ACTION_DIM, Clip, Done, Env, EnvConfig, Humanoid};

/// One candidate: a name and what it changes in the model's options.
struct Setting {
    name: &'static str,
    apply: fn(&mut MjOption),
}

fn solver(o: &mut MjOption, s: MjtSolver, iterations: i32) {
    o.solver = s as i32;
    o.iterations = iterations;
}

fn disable(o: &mut MjOption, bit: MjtDisableBit) {
    o.disableflags |= bit as i32;
}

/// PGS with at most `ITERATIONS` iterations and island discovery off.
fn pgs_without_islands<const ITERATIONS: i32>(o: &mut MjOption) {
    solver(o, MjtSolver::mjSOL_PGS, ITERATIONS);
    disable(o, MjtDisableBit::mjDSBL_ISLAND);
}

const SETTINGS: &[Setting] = &[
    Setting {
        name: "today",
        apply: |_| {},
    },
    // The same options again: the ratio's noise (and a check that runs are deterministic).
    Setting {
        name: "today (A/A)",
        apply: |_| {},
    },
    // MuJoCo's defaults for the solver, cone, Jacobian and flags (with the model's integrator
    // and time step).
    Setting {
        name: "newton it100 (mujoco default)",
        apply: |o| {
            solver(o, MjtSolver::mjSOL_NEWTON, 100);
            o.tolerance = 1e-8;
            o.ls_iterations = 50;
            o.cone = MjtCone::mjCONE_PYRAMIDAL as i32;
            o.jacobian = MjtJacobian::mjJAC_AUTO as i32;
            o.disableflags = 0;
        },
    },
    Setting {
        name: "newton it20",
        apply: |o| solver(o, MjtSolver::mjSOL_NEWTON, 20),
    },
    Setting {
        name: "newton it10",
        apply: |o| solver(o, MjtSolver::mjSOL_NEWTON, 10),
    },
    Setting {
        name: "newton it5",
        apply: |o| solver(o, MjtSolver::mjSOL_NEWTON, 5),
    },
    Setting {
        name: "newton it3",
        apply: |o| solver(o, MjtSolver::mjSOL_NEWTON, 3),
    },
    Setting {
        name: "newton it1",
        apply: |o| solver(o, MjtSolver::mjSOL_NEWTON, 1),
    },
    Setting {
        name: "tol1e-6",
        apply: |o| o.tolerance = 1e-6,
    },
    Setting {
        name: "tol1e-4",
        apply: |o| o.tolerance = 1e-4,
    },
    Setting {
        name: "ls10",
        apply: |o| o.ls_iterations = 10,
    },
    Setting {
        name: "ls5",
        apply: |o| o.ls_iterations = 5,
    },
    Setting {
        name: "cg it100",
        apply: |o| solver(o, MjtSolver::mjSOL_CG, 100),
    },
    Setting {
        name: "cg it20",
        apply: |o| solver(o, MjtSolver::mjSOL_CG, 20),
    },
    Setting {
        name: "cg it10",
        apply: |o| solver(o, MjtSolver::mjSOL_CG, 10),
    },
    Setting {
        name: "cg it5",
        apply: |o| solver(o, MjtSolver::mjSOL_CG, 5),
    },
    Setting {
        name: "pgs it100",
        apply: |o| solver(o, MjtSolver::mjSOL_PGS, 100),
    },
    Setting {
        name: "pgs it20",
        apply: |o| solver(o, MjtSolver::mjSOL_PGS, 20),
    },
    Setting {
        name: "pgs it10",
        apply: |o| solver(o, MjtSolver::mjSOL_PGS, 10),
    },
    Setting {
        name: "pgs it5",
        apply: |o| solver(o, MjtSolver::mjSOL_PGS, 5),
    },
    Setting {
        name: "pgs it3",
        apply: |o| solver(o, MjtSolver::mjSOL_PGS, 3),
    },
    Setting {
        name: "elliptic",
        apply: |o| o.cone = MjtCone::mjCONE_ELLIPTIC as i32,
    },
    // `auto` picks dense below 60 dofs (34 here): dense is today's in effect.
    Setting {
        name: "dense",
        apply: |o| o.jacobian = MjtJacobian::mjJAC_DENSE as i32,
    },
    Setting {
        name: "sparse",
        apply: |o| o.jacobian = MjtJacobian::mjJAC_SPARSE as i32,
    },
    Setting {
        name: "no filterparent",
        apply: |o| disable(o, MjtDisableBit::mjDSBL_FILTERPARENT),
    },
    Setting {
        name: "no midphase",
        apply: |o| disable(o, MjtDisableBit::mjDSBL_MIDPHASE),
    },
    Setting {
        name: "no warmstart",
        apply: |o| disable(o, MjtDisableBit::mjDSBL_WARMSTART),
    },
    Setting {
        name: "no island",
        apply: |o| disable(o, MjtDisableBit::mjDSBL_ISLAND),
    },
    Setting {
        name: "warmstart on",
        apply: |o| o.disableflags &= !(MjtDisableBit::mjDSBL_WARMSTART as i32),
    },
    Setting {
        name: "island on",
        apply: |o| o.disableflags &= !(MjtDisableBit::mjDSBL_ISLAND as i32),
    },
    Setting {
        name: "no sensor",
        apply: |o| disable(o, MjtDisableBit::mjDSBL_SENSOR),
    },
    Setting {
        name: "implicitfast",
        apply: |o| o.integrator = MjtIntegrator::mjINT_IMPLICITFAST as i32,
    },
    Setting {
        name: "newton it5 tol1e-6 ls10",
        apply: |o| {
            solver(o, MjtSolver::mjSOL_NEWTON, 5);
            o.tolerance = 1e-6;
            o.ls_iterations = 10;
        },
    },
    Setting {
        name: "newton tol1e-6 no island",
        apply: |o| {
            o.solver = MjtSolver::mjSOL_NEWTON as i32;
            o.tolerance = 1e-6;
            disable(o, MjtDisableBit::mjDSBL_ISLAND);
        },
    },
    Setting {
        name: "newton it5 tol1e-6 ls10 no island",
        apply: |o| {
            solver(o, MjtSolver::mjSOL_NEWTON, 5);
            o.tolerance = 1e-6;
            o.ls_iterations = 10;
            disable(o, MjtDisableBit::mjDSBL_ISLAND);
        },
    },
    Setting {
        name: "pgs it10 no island",
        apply: pgs_without_islands::<10>,
    },
    Setting {
        name: "pgs it5 no island",
        apply: pgs_without_islands::<5>,
    },
    Setting {
        name: "pgs it3 no island",
        apply: pgs_without_islands::<3>,
    },
    Setting {
        name: "pgs it2 no island",
        apply: pgs_without_islands::<2>,
    },
    Setting {
        name: "pgs it1 no island",
        apply: pgs_without_islands::<1>,
    },
    Setting {
        name: "pgs it20 no island",
        apply: pgs_without_islands::<20>,
    },
    Setting {
        name: "pgs it10 elliptic",
        apply: |o| {
            solver(o, MjtSolver::mjSOL_PGS, 10);
            o.cone = MjtCone::mjCONE_ELLIPTIC as i32;
        },
    },
];

/// Policy steps per timing block, per clip.
const ENV_BLOCK: usize = 200;
/// Start times per clip for tracking.
const STARTS: usize = 24;
/// The most policy steps a tracking run goes on for (the survival measure).
const SURVIVAL_CAP: usize = 90;

/// `struct timespec` on 64-bit Linux.
#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

unsafe extern "C" {
    fn clock_gettime(clock: i32, time: *mut Timespec) -> i32;
}

/// Linux's `CLOCK_THREAD_CPUTIME_ID`.
const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

/// CPU time of this thread in nanoseconds, exact to the call (unlike `/proc`'s schedstat,
/// which lags by up to a scheduler tick).
fn thread_time_ns() -> u64 {
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid `timespec` to write; the clock id is a Linux constant.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// A physics state to step from: qpos, qvel, ctrl, qacc_warmstart.
type State = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// One setting's model and bare data, and what its timing saw.
struct Subject {
    humanoid: Arc<Humanoid>,
    data: sim::env::Data,
    bad: usize,
    niter: u64,
    mj_steps: u64,
}

impl Subject {
    fn new(setting: &Setting) -> Subject {
        let mut humanoid = Humanoid::new().expect("model loads");
        (setting.apply)(humanoid.model_mut().opt_mut());
        let humanoid = Arc::new(humanoid);
        let data = humanoid.new_data();
        Subject {
            humanoid,
            data,
            bad: 0,
            niter: 0,
            mj_steps: 0,
        }
    }

    /// Walk and run environments with reference-state starts drawn from `seed`: every setting
    /// gets the same starts in a round.
    fn envs(&self, clips: &[Arc<Clip>], seed: u64) -> Vec<Env> {
        clips
            .iter()
            .enumerate()
            .map(|(i, clip)| {
                let rng = env_rng(seed, i as u64);
                Env::new(
                    self.humanoid.clone(),
                    clip.clone(),
                    EnvConfig::default(),
                    rng,
                )
                .expect("env builds")
            })
            .collect()
    }

    /// CPU nanoseconds for [`ENV_BLOCK`] policy steps of each of new environments.
    fn time_env_block(&mut self, clips: &[Arc<Clip>], seed: u64) -> u64 {
        let mut envs = self.envs(clips, seed);
        let mut targets = [0.0f32; ACTION_DIM];
        let start = thread_time_ns();
        for env in &mut envs {
            for _ in 0..ENV_BLOCK {
                env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
                let out = env.step(&targets).expect("valid action");
                if out.done.is_done() {
                    self.bad += (out.pose_error >= std::f32::consts::PI) as usize;
                    env.reset();
                }
            }
        }
        thread_time_ns() - start
    }

    /// CPU nanoseconds for 4 `mj_step`s from each state.
    fn time_mj_block(&mut self, states: &[State]) -> u64 {
        let mut total = 0;
        for (qpos, qvel, ctrl, warm) in states {
            self.data.qpos_mut().copy_from_slice(qpos);
            self.data.qvel_mut().copy_from_slice(qvel);
            self.data.ctrl_mut().copy_from_slice(ctrl);
            self.data.qacc_warmstart_mut().copy_from_slice(warm);
            let start = thread_time_ns();
            for _ in 0..4 {
                self.data.step();
                let islands = self.data.nisland().max(1) as usize;
                self.niter += self.data.solver_niter()[..islands].iter().sum::<i32>() as u64;
            }
            total += thread_time_ns() - start;
            self.mj_steps += 4;
        }
        total
    }

    /// `qacc` of `mj_forward` at each state.
    fn accelerations(&mut self, states: &[State]) -> Vec<Vec<f64>> {
        states
            .iter()
            .map(|(qpos, qvel, ctrl, warm)| {
                self.data.qpos_mut().copy_from_slice(qpos);
                self.data.qvel_mut().copy_from_slice(qvel);
                self.data.ctrl_mut().copy_from_slice(ctrl);
                self.data.qacc_warmstart_mut().copy_from_slice(warm);
                self.data.forward();
                self.data.qacc().to_vec()
            })
            .collect()
    }
}

/// Tracking of one clip under one setting.
#[derive(Default)]
struct Tracking {
    err: f64,
    falls: usize,
    survival: f64,
    bad: usize,
}

fn track(humanoid: &Arc<Humanoid>, clip: &Arc<Clip>, horizon: usize) -> Tracking {
    let mut env = Env::new(
        humanoid.clone(),
        clip.clone(),
        EnvConfig::eval(),
        env_rng(0, 0),
    )
    .expect("env");
    let mut targets = [0.0f32; ACTION_DIM];
    let (mut err_sum, mut err_n) = (0.0f64, 0usize);
    let mut result = Tracking::default();
    for i in 0..STARTS {
        env.reset_at(clip.duration() * i as f64 / STARTS as f64);
        let mut steps = 0;
        while steps < SURVIVAL_CAP {
            env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
            let out = env.step(&targets).expect("valid action");
            if out.done == Done::Failure {
                result.bad += (out.pose_error >= std::f32::consts::PI) as usize;
                result.falls += (steps < horizon) as usize;
                break;
            }
            if steps < horizon {
                err_sum += out.pose_error as f64;
                err_n += 1;
            }
            steps += 1;
            if out.done.is_done() {
                break;
            }
        }
        result.survival += steps as f64 / STARTS as f64;
    }
    result.err = err_sum / err_n.max(1) as f64;
    result
}

/// The q-th quantile (0..=1) of `xs`, sorted in place.
fn quantile(xs: &mut [f64], q: f64) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    xs[((xs.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let Some(clips) = ["walk", "run"]
        .iter()
        .map(|name| common::clip_path(name).map(|p| Arc::new(Clip::from_path(p).expect("clip"))))
        .collect::<Option<Vec<_>>>()
    else {
        return;
    };
    let horizons = [15, 8];
    let rounds: usize = std::env::var("STRIDE_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(15);
    let only: Option<Vec<String>> = std::env::var("STRIDE_BENCH_ONLY")
        .ok()
        .map(|v| v.split(',').map(|s| s.trim().to_string()).collect());
    let settings: Vec<&Setting> = SETTINGS
        .iter()
        .enumerate()
        .filter(|(i, s)| *i == 0 || only.as_ref().is_none_or(|o| o.iter().any(|n| n == s.name)))
        .map(|(_, s)| s)
        .collect();

    // States for the bare `mj_step` timing: every third policy step of today's walk and run
    // tracking from reference-state starts.
    let mut states: Vec<State> = Vec::new();
    {
        let today = Subject::new(settings[0]);
        let mut targets = [0.0f32; ACTION_DIM];
        for mut env in today.envs(&clips, 1 << 32) {
            for step in 0..600 {
                let d = env.data();
                let before = (
                    d.qpos().to_vec(),
                    d.qvel().to_vec(),
                    d.qacc_warmstart().to_vec(),
                );
                env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
                let out = env.step(&targets).expect("valid action");
                if step % 3 == 0 {
                    states.push((before.0, before.1, env.data().ctrl().to_vec(), before.2));
                }
                if out.done.is_done() {
                    env.reset();
                }
            }
        }
    }

    let mut subjects: Vec<Subject> = settings.iter().map(|s| Subject::new(s)).collect();
    let mut env_ratios = vec![Vec::new(); settings.len()];
    let (mut base_env_ns, mut base_mj_ns, mut base_blocks) = (0u64, 0u64, 0u64);
    let mut mj_ratios = vec![Vec::new(); settings.len()];
    // One warm-up round, then the measured ones.
    for round in 0..=rounds {
        for i in 1..settings.len() {
            let seed = (round * settings.len() + i) as u64;
            // A B in even rounds, B A in odd ones: whatever favours the first of a pair
            // cancels too.
            let (base_env, env, base_mj, mj);
            if round % 2 == 0 {
                base_env = subjects[0].time_env_block(&clips, seed);
                env = subjects[i].time_env_block(&clips, seed);
                base_mj = subjects[0].time_mj_block(&states);
                mj = subjects[i].time_mj_block(&states);
            } else {
                env = subjects[i].time_env_block(&clips, seed);
                base_env = subjects[0].time_env_block(&clips, seed);
                mj = subjects[i].time_mj_block(&states);
                base_mj = subjects[0].time_mj_block(&states);
            }
            if round > 0 {
                env_ratios[i].push(base_env as f64 / env as f64);
                base_env_ns += base_env;
                base_mj_ns += base_mj;
                base_blocks += 1;
                mj_ratios[i].push(base_mj as f64 / mj as f64);
            }
        }
        eprint!("\rround {round}/{rounds}");
    }
    eprintln!();
    if base_blocks > 0 {
        println!(
            "today: {:.1} µs CPU per policy step (Env::step), {:.1} µs per mj_step; {} states",
            base_env_ns as f64 / 1e3 / (base_blocks * (ENV_BLOCK * clips.len()) as u64) as f64,
            base_mj_ns as f64 / 1e3 / (base_blocks * 4 * states.len() as u64) as f64,
            states.len()
        );
    }

    let tracking: Vec<Vec<Tracking>> = subjects
        .iter()
        .map(|s| {
            clips
                .iter()
                .zip(horizons)
                .map(|(clip, h)| track(&s.humanoid, clip, h))
                .collect()
        })
        .collect();

    // How far each setting's accelerations are from today's at the same states: the mean
    // and the 95th percentile over states of |Δqacc| / |qacc|.
    let today_qacc = subjects[0].accelerations(&states);
    let qacc_err: Vec<(f64, f64)> = subjects
        .iter_mut()
        .map(|s| {
            let mut rel: Vec<f64> = s
                .accelerations(&states)
                .iter()
                .zip(&today_qacc)
                .map(|(a, b)| {
                    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
                    let n: f64 = b.iter().map(|y| y * y).sum();
                    (d / n.max(1e-12)).sqrt()
                })
                .collect();
            let mean = rel.iter().sum::<f64>() / rel.len() as f64;
            (mean, quantile(&mut rel, 0.95))
        })
        .collect();

    println!(
        "{:<34} {:>17} {:>17} {:>5} {:>15} | {:>15} {:>4} {:>5} | {:>15} {:>4} {:>5} | {:>3}",
        "setting",
        "env × (q1–q3)",
        "mj × (q1–q3)",
        "iter",
        "Δqacc mean/p95",
        "walk err (Δ%)",
        "fall",
        "surv",
        "run err (Δ%)",
        "fall",
        "surv",
        "bad"
    );
    let today = &tracking[0];
    for (i, setting) in settings.iter().enumerate() {
        let ratio = |xs: &mut Vec<f64>| {
            if xs.is_empty() {
                format!("{:>17}", "1")
            } else {
                let (q1, m, q3) = (quantile(xs, 0.25), quantile(xs, 0.5), quantile(xs, 0.75));
                format!("{m:>5.3} ({q1:.3}–{q3:.3})")
            }
        };
        let s = &subjects[i];
        let clip = |c: usize| {
            let t = &tracking[i][c];
            let delta = 100.0 * (t.err / today[c].err - 1.0);
            format!(
                "{:.4} ({delta:>+5.1}) {:>4} {:>5.1}",
                t.err, t.falls, t.survival
            )
        };
        let bad = s.bad + tracking[i].iter().map(|t| t.bad).sum::<usize>();
        println!(
            "{:<34} {} {} {:>5.2} {:>7.1e}/{:>7.1e} | {} | {} | {:>3}",
            setting.name,
            ratio(&mut env_ratios[i]),
            ratio(&mut mj_ratios[i]),
            s.niter as f64 / s.mj_steps.max(1) as f64,
            qacc_err[i].0,
            qacc_err[i].1,
            clip(0),
            clip(1),
            bad
        );
    }
}
