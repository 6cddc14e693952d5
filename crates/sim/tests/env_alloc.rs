//! The step hot path allocates nothing: counted with a global allocator in this test binary.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use sim::env::env_rng;
use sim::{ACTION_DIM, Clip, Env, EnvConfig, Humanoid, VecEnv, VecEnvConfig};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_and_resetting_allocate_nothing() {
    let Some(path) = common::clip_path("walk") else {
        return;
    };
    let humanoid = Arc::new(Humanoid::new().unwrap());
    let walk = Arc::new(Clip::from_path(path).unwrap());
    let mut env = Env::new(
        humanoid.clone(),
        walk.clone(),
        EnvConfig::default(),
        env_rng(1, 0),
    )
    .unwrap();
    let mut vec_env = VecEnv::new(
        humanoid,
        walk,
        VecEnvConfig {
            num_envs: 4,
            threads: 1,
            ..VecEnvConfig::default()
        },
    )
    .unwrap();
    let mut targets = [0.0f32; ACTION_DIM];
    let actions = vec![0.0f32; 4 * ACTION_DIM];
    // Warm up (the thread pool's first job, lazily initialised statics).
    vec_env.step(&actions).unwrap();

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut dones = 0;
    for _ in 0..200 {
        env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
        if env.step(&targets).unwrap().done.is_done() {
            dones += 1;
            env.reset();
        }
    }
    let single = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(dones > 0, "the run should include resets");
    assert_eq!(
        single, 0,
        "Env::step and Env::reset allocated {single} times"
    );

    // Zero actions: the walkers fall, so auto-resets happen too. The environments allocate
    // nothing; rayon's job queue allocates one block per 63 jobs injected into the pool
    // (crossbeam's `Injector`), i.e. once per 63 steps, independent of the number of envs.
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let steps = 630;
    for _ in 0..steps {
        vec_env.step(&actions).unwrap();
    }
    let vectorised = ALLOCATIONS.load(Ordering::Relaxed) - before;
    eprintln!("VecEnv: {vectorised} allocations in {steps} steps");
    assert!(
        vectorised <= steps / 63 + 1,
        "VecEnv::step allocated {vectorised} times in {steps} steps"
    );
}
