//! The imitation environment: termination, reference tracking, AMP observations, the reward,
//! determinism of the vector environment, time limits.

mod common;

use std::sync::Arc;

use sim::env::{ReferenceSampler, clip_state, env_rng, reference_amp_obs};
use sim::math::Quat;
use sim::mujoco_rs::prelude::*;
use sim::{
    ACTION_DIM, AMP_FRAME_DIM, AMP_OBS_DIM, ActionOffset, Clip, Done, Env, EnvConfig, EnvError,
    Humanoid, Joint, OBS_DIM, ResetMode, TorqueLimit, VecEnv, VecEnvConfig,
};

fn humanoid() -> Arc<Humanoid> {
    Arc::new(Humanoid::new().expect("the embedded model loads"))
}

fn load(name: &str) -> Option<Arc<Clip>> {
    common::clip_path(name).map(|p| Arc::new(Clip::from_path(p).expect("clip loads")))
}

fn eval_env(h: &Arc<Humanoid>, clip: &Arc<Clip>) -> Env {
    Env::new(h.clone(), clip.clone(), EnvConfig::eval(), env_rng(0, 0)).unwrap()
}

/// Steps with the clip's hinge angles at the end of each step as PD targets; returns the
/// worst pose error, the root height range and the reward sum over `steps` steps, or the step
/// at which the episode ended.
fn track_reference(env: &mut Env, steps: usize) -> Result<(f32, f64, f64, f32), (usize, Done)> {
    let mut targets = [0.0f32; ACTION_DIM];
    let (mut worst, mut low, mut high, mut reward) = (0.0f32, f64::INFINITY, 0.0f64, 0.0f32);
    for step in 0..steps {
        env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
        let out = env.step(&targets).unwrap();
        if out.done != Done::No {
            return Err((step, out.done));
        }
        worst = worst.max(out.pose_error);
        let z = env.data().qpos()[2];
        low = low.min(z);
        high = high.max(z);
        reward += out.reward;
    }
    Ok((worst, low, high, reward / steps as f32))
}

#[test]
fn sizes_are_as_documented() {
    assert_eq!(OBS_DIM, 229);
    assert_eq!(AMP_FRAME_DIM, 105);
    assert_eq!(AMP_OBS_DIM, 210);
    assert_eq!(ACTION_DIM, 28);
    let h = humanoid();
    let env = eval_env(&h, &common::standing_clip(1.0, true));
    assert_eq!(env.observation().len(), OBS_DIM);
    assert_eq!(env.amp_observation().len(), AMP_OBS_DIM);
    // Standing at the zero pose: root height, feet below the root, phase sin/cos = (0, 1).
    let obs = env.observation();
    assert!((obs[0] - 0.8815).abs() < 0.01, "root height {}", obs[0]);
    assert_eq!(&obs[OBS_DIM - 2..], &[0.0, 1.0]);
    // Body 11 (right ankle, the 10th after the root) is below and right of the root.
    let ankle = &obs[1 + 3 * 10..1 + 3 * 11];
    assert!(
        ankle[2] < -0.8 && ankle[1] < -0.05,
        "right ankle at {ankle:?}"
    );
}

#[test]
fn passive_humanoid_falls_and_terminates_with_failure() {
    let mut h = Humanoid::new().unwrap();
    h.model_mut().opt_mut().disableflags |= MjtDisableBit::mjDSBL_ACTUATION as i32;
    let h = Arc::new(h);
    let mut env = eval_env(&h, &common::standing_clip(1.0, true));
    let action = [0.0f32; ACTION_DIM];
    let mut ended = None;
    for step in 0..90 {
        let out = env.step(&action).unwrap();
        if out.done.is_done() {
            ended = Some((step, out.done));
            break;
        }
    }
    let (step, done) = ended.expect("the passive humanoid terminates within 3 s");
    assert_eq!(done, Done::Failure);
    assert!(step >= 3, "terminated already at step {step}");
    assert!(
        env.data().qpos()[2] < 0.6,
        "root height {} at termination",
        env.data().qpos()[2]
    );
    // The same start with the PD controller on does not terminate in that time.
    let mut active = eval_env(&humanoid(), &common::standing_clip(1.0, true));
    for _ in 0..=step {
        assert_eq!(active.step(&action).unwrap().done, Done::No);
    }
}

#[test]
fn reference_pd_targets_keep_the_walk_upright_and_close_for_half_a_second() {
    let h = humanoid();
    let Some(walk) = load("walk") else { return };
    let mut env = eval_env(&h, &walk);
    // From the clip start and from two other reference states.
    for start in [0.0, 0.4, 0.8] {
        env.reset_at(start);
        let (worst, low, high, mean_reward) = track_reference(&mut env, 15)
            .unwrap_or_else(|e| panic!("walk from {start} s ended early: {e:?}"));
        // Measured: worst 0.20–0.25 rad, root 0.839–0.864 m, mean reward 0.86–0.89; these
        // open-loop runs fall after 27–36 steps (0.9–1.2 s).
        assert!(worst < 0.3, "walk from {start}: pose error {worst} rad");
        assert!(
            low > 0.80 && high < 0.95,
            "walk from {start}: root height in [{low}, {high}]"
        );
        assert!(
            mean_reward > 0.75,
            "walk from {start}: mean reward {mean_reward}"
        );
    }
}

#[test]
fn reference_pd_targets_hold_jog_and_run_for_a_quarter_second() {
    // Open-loop PD tracking is not a controller: jog and run fall after 15–20 steps
    // (0.5–0.67 s; walk after about 1 s), and the joint damping (DeepMimic's Kd, which damps
    // toward zero velocity) makes fast joints lag their targets. The first quarter second
    // (8 steps) still stands: measured worst pose error 0.25–0.26 rad (jog), 0.47–0.49 rad
    // (run), lowest root 0.77–0.82 m (jog), 0.69–0.81 m (run).
    let h = humanoid();
    for name in ["jog", "run"] {
        let Some(clip) = load(name) else { return };
        let mut env = eval_env(&h, &clip);
        for start in [0.0, 0.3] {
            env.reset_at(start);
            let (worst, low, _, _) = track_reference(&mut env, 8)
                .unwrap_or_else(|e| panic!("{name} from {start} s ended early: {e:?}"));
            assert!(worst < 0.6, "{name} from {start}: pose error {worst} rad");
            assert!(low > 0.6, "{name} from {start}: root height {low}");
        }
    }
}

#[test]
fn time_outs_are_reported_as_time_limit_not_failure() {
    let h = humanoid();
    let config = EnvConfig {
        episode_seconds: 0.5,
        ..EnvConfig::eval()
    };
    let mut env = Env::new(
        h.clone(),
        common::standing_clip(1.0, true),
        config,
        env_rng(0, 0),
    )
    .unwrap();
    let action = [0.0f32; ACTION_DIM];
    for step in 0..14 {
        assert_eq!(env.step(&action).unwrap().done, Done::No, "step {step}");
    }
    assert_eq!(env.step(&action).unwrap().done, Done::TimeLimit);
    assert!((env.episode_time() - 0.5).abs() < 1e-9);

    // A clip that does not loop times out at its end.
    let mut env = eval_env(&h, &common::standing_clip(0.2, false));
    let dones: Vec<Done> = (0..6).map(|_| env.step(&action).unwrap().done).collect();
    assert_eq!(dones[..5], [Done::No; 5]);
    assert_eq!(dones[5], Done::TimeLimit);

    // The vector environment flags it as truncated, keeps the terminal observation apart and
    // resets.
    let mut vec_env = VecEnv::new(
        h,
        common::standing_clip(1.0, true),
        VecEnvConfig {
            env: config,
            num_envs: 2,
            seed: 1,
            threads: 1,
        },
    )
    .unwrap();
    let actions = [0.0f32; 2 * ACTION_DIM];
    for _ in 0..14 {
        vec_env.step(&actions).unwrap();
        assert_eq!(vec_env.dones(), [Done::No; 2]);
    }
    let before = vec_env.observations().to_vec();
    vec_env.step(&actions).unwrap();
    assert_eq!(vec_env.dones(), [Done::TimeLimit; 2]);
    assert_eq!(vec_env.truncated(), [1.0; 2]);
    assert_eq!(vec_env.terminated(), [0.0; 2]);
    assert_eq!(vec_env.episode_lengths(), [15; 2]);
    assert_eq!(vec_env.envs()[0].episode_steps(), 0, "auto-reset");
    // Terminal observation: after 15 steps, close to but not the one before; the new
    // observation is the start again.
    let terminal = &vec_env.terminal_observations()[..OBS_DIM];
    assert_ne!(terminal, &before[..OBS_DIM]);
    assert_ne!(terminal, &vec_env.observations()[..OBS_DIM]);
}

#[test]
fn reference_amp_observations_are_finite_with_the_documented_size() {
    let h = humanoid();
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        let mut rng = env_rng(3, 0);
        let batch = reference_amp_obs(h.clone(), clip.clone(), &mut rng, 300).unwrap();
        assert_eq!(batch.len(), 300 * AMP_OBS_DIM);
        assert!(batch.iter().all(|x| x.is_finite()), "{name}");
        for sample in batch.chunks_exact(AMP_OBS_DIM) {
            let (a, b) = sample.split_at(AMP_FRAME_DIM);
            // Root heights of a moving humanoid, tangent and normal are unit vectors, and the
            // two frames of a pair are one policy step apart (close, but not equal).
            for frame in [a, b] {
                assert!(
                    frame[0] > 0.6 && frame[0] < 1.0,
                    "{name}: height {}",
                    frame[0]
                );
                let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
                assert!((norm(&frame[1..4]) - 1.0).abs() < 1e-5);
                assert!((norm(&frame[4..7]) - 1.0).abs() < 1e-5);
            }
            let step: f32 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum();
            assert!(step > 0.0, "{name}: the two frames are equal");
        }
        // Pairs never straddle the wrap: every first frame's time is at most duration − 1/30.
        let sampler = ReferenceSampler::new(h.clone(), clip.clone(), 1.0 / 30.0).unwrap();
        assert!((sampler.max_start_time() - (clip.duration() - 1.0 / 30.0)).abs() < 1e-12);
    }
}

#[test]
fn reference_amp_obs_equal_the_env_amp_obs_for_the_same_state() {
    let h = humanoid();
    let Some(run) = load("run") else { return };
    let mut env = eval_env(&h, &run);
    let dt = env.policy_dt();
    let mut sampler = ReferenceSampler::new(h.clone(), run.clone(), dt).unwrap();
    for t in [0.0, 0.2, 0.41, run.duration() - dt - 1e-6] {
        let (q0, v0) = clip_state(&h, &run, t);
        let (q1, v1) = clip_state(&h, &run, t + dt);
        env.set_state(&q0, &v0, t).unwrap();
        let first = *env.amp_frame();
        env.set_state(&q1, &v1, t + dt).unwrap();
        let second = *env.amp_frame();
        let mut reference = vec![0.0f32; AMP_OBS_DIM];
        sampler.write_sample(t, &mut reference);
        assert_eq!(&reference[..AMP_FRAME_DIM], &first[..], "t = {t}");
        assert_eq!(&reference[AMP_FRAME_DIM..], &second[..], "t = {t}");
    }
}

#[test]
fn task_reward_is_one_at_the_reference_and_lower_away_from_it() {
    let h = humanoid();
    let Some(walk) = load("walk") else { return };
    let mut env = eval_env(&h, &walk);
    for t in [0.0, 0.5, 1.0] {
        let (qpos, qvel) = clip_state(&h, &walk, t);
        env.set_state(&qpos, &qvel, t).unwrap();
        let (terms, pose_error) = env.evaluate();
        assert!(terms.total >= 0.95, "t = {t}: {terms:?}");
        assert!((terms.total - 1.0).abs() < 1e-9, "t = {t}: {terms:?}");
        assert!(pose_error < 1e-6, "t = {t}: pose error {pose_error}");

        // A bent knee lowers the pose and end-effector terms, not the velocity term.
        let knee = h.joint(Joint::RightKnee).qpos.start;
        let mut bent = qpos.clone();
        bent[knee] -= 0.5;
        env.set_state(&bent, &qvel, t).unwrap();
        let (bent_terms, bent_error) = env.evaluate();
        assert!(bent_terms.total < 0.95, "{bent_terms:?}");
        assert!(bent_terms.pose < 0.99 && bent_terms.end_effector < 0.9);
        assert!((bent_terms.velocity - 1.0).abs() < 1e-9);
        let expected = (0.5f64.powi(2) / 12.0).sqrt();
        assert!(
            (bent_error - expected).abs() < 1e-6,
            "pose error {bent_error}"
        );

        // Standing 0.3 m beside the clip's path lowers the root term only: every other term is
        // relative to the root or compares velocities.
        let mut beside = qpos.clone();
        beside[1] += 0.3;
        env.set_state(&beside, &qvel, t).unwrap();
        let (beside_terms, _) = env.evaluate();
        let expected_root = (-5.0f64 * 0.09).exp();
        assert!(
            (beside_terms.root - expected_root).abs() < 1e-6,
            "{beside_terms:?}"
        );
        assert!((beside_terms.pose - 1.0).abs() < 1e-9);
        assert!((beside_terms.end_effector - 1.0).abs() < 1e-9);
        assert!(
            (beside_terms.total - 1.0).abs() < 1e-9,
            "root weight 0 by default"
        );
        assert!(
            (beside_terms.heading - 1.0).abs() < 1e-9,
            "{beside_terms:?}"
        );

        // Turned 15° about the vertical: the heading term is exp(−10·Δψ²), whichever way.
        for degrees in [15.0f64, -15.0] {
            let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], degrees.to_radians());
            let mut turned = qpos.clone();
            let q = yaw * Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
            turned[3..7].copy_from_slice(&q.to_array());
            env.set_state(&turned, &qvel, t).unwrap();
            let (turned_terms, _) = env.evaluate();
            let expected = (-10.0 * degrees.to_radians().powi(2)).exp();
            assert!(
                (turned_terms.heading - expected).abs() < 1e-6,
                "{degrees}°: {turned_terms:?}"
            );
            assert!(turned_terms.pose < 1.0 && (turned_terms.root - 1.0).abs() > 1e-6);
            assert!(
                (turned_terms.lateral - 1.0).abs() < 1e-9,
                "{turned_terms:?}"
            );
        }

        // The lateral term prices only the distance beside the clip's line of travel (its
        // cycle's displacement): 0.3 m ahead on the line costs nothing, 0.3 m to either side
        // exp(−2·0.09), and the yaw (above) does not enter it.
        let travel = walk.cycle_offset();
        let along = [travel[0], travel[1]].map(|v| v / travel[0].hypot(travel[1]));
        let across = [-along[1], along[0]];
        for (direction, expected) in [
            (along, 1.0),
            (across, (-2.0f64 * 0.09).exp()),
            (across.map(|v| -v), (-2.0f64 * 0.09).exp()),
        ] {
            let mut moved = qpos.clone();
            moved[0] += 0.3 * direction[0];
            moved[1] += 0.3 * direction[1];
            env.set_state(&moved, &qvel, t).unwrap();
            let (moved_terms, _) = env.evaluate();
            assert!(
                (moved_terms.lateral - expected).abs() < 1e-6,
                "{direction:?}: {moved_terms:?}"
            );
            assert!((moved_terms.root - 1.0).abs() > 1e-3, "{moved_terms:?}");
            assert!(
                (moved_terms.total - 1.0).abs() < 1e-9,
                "lateral weight 0 by default"
            );
        }

        // Moving faster lowers the velocity and COM terms only.
        let mut fast = qvel.clone();
        fast[0] += 1.0;
        let hip = h.joint(Joint::LeftHip).qvel.start;
        fast[hip] += 3.0;
        env.set_state(&qpos, &fast, t).unwrap();
        let (fast_terms, _) = env.evaluate();
        assert!(
            fast_terms.velocity < 0.99 && fast_terms.com < 0.5,
            "{fast_terms:?}"
        );
        assert!((fast_terms.pose - 1.0).abs() < 1e-9);
    }
    // After a step from the reference with reference targets the reward stays high.
    env.reset_at(0.0);
    let mut targets = [0.0f32; ACTION_DIM];
    env.reference_targets(env.policy_dt(), &mut targets);
    let out = env.step(&targets).unwrap();
    assert!(out.reward > 0.8 && out.reward < 1.0, "{out:?}");
}

#[test]
fn observations_do_not_depend_on_heading_or_position_on_the_floor_but_the_reference_offset_does() {
    let h = humanoid();
    let Some(jog) = load("jog") else { return };
    let mut env = eval_env(&h, &jog);
    let t = 0.37;
    let (qpos, qvel) = clip_state(&h, &jog, t);
    env.set_state(&qpos, &qvel, t).unwrap();
    let (obs, amp) = (env.observation().to_vec(), *env.amp_frame());
    // On the reference: no offset, the same heading.
    let reference = OBS_DIM - 6..OBS_DIM - 2;
    let at_reference = &obs[reference.clone()];
    for (got, expected) in at_reference.iter().zip([0.0, 0.0, 1.0, 0.0]) {
        assert!((got - expected).abs() < 1e-5, "{at_reference:?}");
    }
    // The same state turned by 2 rad about the vertical and moved on the floor.
    let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], 2.0);
    let mut turned = qpos.clone();
    let p = yaw.rotate([qpos[0], qpos[1], qpos[2]]);
    turned[0] = p[0] + 3.0;
    turned[1] = p[1] - 1.5;
    turned[2] = p[2];
    let q = yaw * Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
    turned[3..7].copy_from_slice(&q.to_array());
    let mut turned_vel = qvel.clone();
    turned_vel[..3].copy_from_slice(&yaw.rotate([qvel[0], qvel[1], qvel[2]]));
    env.set_state(&turned, &turned_vel, t).unwrap();
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 2e-5);
    let turned_obs = env.observation();
    assert!(
        close(&obs[..reference.start], &turned_obs[..reference.start])
            && close(&obs[reference.end..], &turned_obs[reference.end..]),
        "policy observation changed"
    );
    assert!(close(&amp, env.amp_frame()), "AMP frame changed");
    // The reference, which stayed where it was, is now behind the character's turn: it
    // faces 2 rad clockwise of the character, and its root is where the character's root
    // was, seen from the turned and moved one.
    let seen = &turned_obs[reference];
    assert!((seen[2] - 2.0f32.cos()).abs() < 1e-5, "{seen:?}");
    assert!((seen[3] + 2.0f32.sin()).abs() < 1e-5, "{seen:?}");
    let back = yaw
        .conjugate()
        .rotate([qpos[0] - turned[0], qpos[1] - turned[1], 0.0]);
    let heading_back = {
        // The offset is in the character's heading frame, whose yaw is the clip's plus 2 rad.
        let clip_yaw = Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
        let forward = clip_yaw.rotate([1.0, 0.0, 0.0]);
        let clip_heading = forward[1].atan2(forward[0]);
        Quat::from_axis_angle([0.0, 0.0, 1.0], -clip_heading).rotate(back)
    };
    assert!(
        (f64::from(seen[0]) - heading_back[0]).abs() < 1e-4,
        "{seen:?} vs {heading_back:?}"
    );
    assert!(
        (f64::from(seen[1]) - heading_back[1]).abs() < 1e-4,
        "{seen:?} vs {heading_back:?}"
    );
}

#[test]
fn reference_state_init_lifts_sunk_feet_and_starts_at_random_times() {
    let h = humanoid();
    let Some(run) = load("run") else { return };
    let mut env = Env::new(h.clone(), run.clone(), EnvConfig::default(), env_rng(5, 0)).unwrap();
    let mut lifted = 0;
    let mut times = Vec::new();
    for _ in 0..60 {
        env.reset();
        let t = env.motion_time();
        assert!((0.0..run.duration()).contains(&t));
        times.push(t);
        let lowest = h.lowest_point(env.data());
        assert!(lowest > -1e-9, "a geom starts {lowest} m inside the floor");
        let clip_height = run.pose_at(t).root_pos[2];
        let height = env.data().qpos()[2];
        assert!(height >= clip_height - 1e-12);
        if height > clip_height + 1e-3 {
            lifted += 1;
            assert!(lowest.abs() < 1e-9, "lifted too far: lowest point {lowest}");
        }
    }
    assert!(lifted > 0, "the run clip sinks: some starts must be lifted");
    times.sort_by(f64::total_cmp);
    times.dedup();
    assert_eq!(times.len(), 60, "reset times repeat");
    // Eval mode starts at the clip's start.
    env.reset_with(ResetMode::ClipStart);
    assert_eq!(env.motion_time(), 0.0);
}

/// Runs a vector environment for `steps` with actions that are the reference targets plus
/// deterministic noise (large enough that episodes fail and reset); returns every buffer.
fn run_vec_env(clip: &Arc<Clip>, seed: u64, threads: usize, steps: usize) -> Vec<Vec<f32>> {
    let h = humanoid();
    let mut vec_env = VecEnv::new(
        h,
        clip.clone(),
        VecEnvConfig {
            env: EnvConfig {
                episode_seconds: 1.0,
                ..EnvConfig::default()
            },
            num_envs: 5,
            seed,
            threads,
        },
    )
    .unwrap();
    // 0: the caller's pool, rayon's global one here.
    let expected_threads = if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    };
    assert_eq!(vec_env.threads(), expected_threads);
    let mut actions = vec![0.0f32; 5 * ACTION_DIM];
    let mut out = vec![vec_env.observations().to_vec()];
    let mut noise = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..steps {
        for (i, row) in actions.chunks_exact_mut(ACTION_DIM).enumerate() {
            let env = &vec_env.envs()[i];
            env.reference_targets(env.motion_time() + env.policy_dt(), row);
            for a in row.iter_mut() {
                noise ^= noise << 13;
                noise ^= noise >> 7;
                noise ^= noise << 17;
                *a += ((noise >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.6;
            }
        }
        vec_env.step(&actions).unwrap();
        out.push(vec_env.observations().to_vec());
        out.push(vec_env.terminal_observations().to_vec());
        out.push(vec_env.amp_observations().to_vec());
        out.push(vec_env.rewards().to_vec());
        out.push(vec_env.pose_errors().to_vec());
        out.push(vec_env.terminated().to_vec());
        out.push(vec_env.truncated().to_vec());
    }
    out
}

#[test]
fn vector_runs_repeat_exactly_for_a_seed_with_any_thread_count() {
    let Some(walk) = load("walk") else { return };
    let steps = 60;
    let one = run_vec_env(&walk, 11, 1, steps);
    let again = run_vec_env(&walk, 11, 1, steps);
    let two = run_vec_env(&walk, 11, 2, steps);
    let three = run_vec_env(&walk, 11, 3, steps);
    let callers = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| run_vec_env(&walk, 11, 0, steps));
    assert!(one == again, "two runs with one thread differ");
    assert!(one == two, "one thread and two threads differ");
    assert!(one == three, "one thread and three threads differ");
    assert!(
        one == callers,
        "one thread and the caller's two-thread pool differ"
    );
    // The run did reset (failures and time-outs) and the seed matters.
    let resets: f32 = one[1..]
        .chunks(7)
        .map(|s| s[5].iter().sum::<f32>() + s[6].iter().sum::<f32>())
        .sum();
    assert!(resets >= 2.0, "only {resets} episodes ended");
    let other = run_vec_env(&walk, 12, 2, 5);
    assert!(other[0] != one[0], "seeds 11 and 12 start alike");
}

#[test]
fn bad_actions_and_states_are_refused() {
    let h = humanoid();
    let mut env = eval_env(&h, &common::standing_clip(1.0, true));
    assert!(matches!(
        env.step(&[0.0; 5]),
        Err(EnvError::ActionLength {
            expected: 28,
            got: 5
        })
    ));
    let mut action = [0.0f32; ACTION_DIM];
    action[7] = f32::NAN;
    assert!(matches!(
        env.step(&action),
        Err(EnvError::NonFiniteAction { index: 7, .. })
    ));
    assert_eq!(env.episode_steps(), 0, "a refused action does not step");
    let (qpos, qvel) = clip_state(&h, &common::standing_clip(1.0, true), 0.0);
    assert!(env.set_state(&qpos[..10], &qvel, 0.0).is_err());
    let mut bad = qvel.clone();
    bad[3] = f64::INFINITY;
    let message = env.set_state(&qpos, &bad, 0.0).unwrap_err().to_string();
    assert!(
        message.contains("qvel") && message.contains("entry 3"),
        "{message}"
    );
    let config = EnvConfig {
        episode_seconds: -1.0,
        ..EnvConfig::default()
    };
    let message = Env::new(h, common::standing_clip(1.0, true), config, env_rng(0, 0))
        .unwrap_err()
        .to_string();
    assert!(message.contains("episode_seconds"), "{message}");
}

#[test]
fn clip_velocities_match_clip_qvel_at_inside_a_cycle_and_stay_in_it_at_the_wrap() {
    let h = humanoid();
    let Some(walk) = load("walk") else { return };
    let window = sim::env::CLIP_VELOCITY_WINDOW;
    let (_, inside) = clip_state(&h, &walk, 0.5);
    let expected = walk.qvel_at(&h, 0.5, window);
    assert!(
        inside
            .iter()
            .zip(&expected)
            .all(|(a, b)| (a - b).abs() < 1e-9)
    );
    // At t = 0 a central difference would straddle the cut; the environment's is one-sided
    // and so matches the forward difference over the first half window.
    let (_, at_start) = clip_state(&h, &walk, 0.0);
    let forward = walk.qvel_at(&h, window / 4.0, window / 2.0);
    assert!(
        at_start
            .iter()
            .zip(&forward)
            .all(|(a, b)| (a - b).abs() < 1e-6)
    );
    assert!(at_start.iter().all(|v| v.is_finite() && v.abs() < 20.0));
}

#[test]
fn body_velocities_in_the_observation_are_mujocos_object_velocities() {
    let h = humanoid();
    let Some(run) = load("run") else { return };
    let mut env = eval_env(&h, &run);
    let (qpos, qvel) = clip_state(&h, &run, 0.3);
    env.set_state(&qpos, &qvel, 0.3).unwrap();
    let data = env.data();
    let q = &data.qpos()[3..7];
    let heading = Quat::new(q[0], q[1], q[2], q[3]).heading();
    let to_heading = Quat::from_axis_angle([0.0, 0.0, 1.0], -heading);
    let obs = env.observation();
    let (linear, angular) = (&obs[133..178], &obs[178..223]);
    for i in 0..15 {
        let body = h.root_body() + i;
        let v = data.object_velocity(MjtObjBase::mjOBJ_XBODY, body, false);
        let expected_angular = to_heading.rotate([v[0], v[1], v[2]]);
        let expected_linear = to_heading.rotate([v[3], v[4], v[5]]);
        for k in 0..3 {
            assert!(
                (linear[3 * i + k] as f64 - expected_linear[k]).abs() < 1e-4,
                "body {i}"
            );
            assert!(
                (angular[3 * i + k] as f64 - expected_angular[k]).abs() < 1e-4,
                "body {i}"
            );
        }
    }
    // The root's entries are its free-joint velocity.
    let root_linear = to_heading.rotate([qvel[0], qvel[1], qvel[2]]);
    assert!((0..3).all(|k| (linear[k] as f64 - root_linear[k]).abs() < 1e-4));
}

#[test]
fn reference_offset_actions_are_corrections_to_the_clip() {
    let h = humanoid();
    let Some(run) = load("run") else { return };
    let offset = EnvConfig {
        action_offset: ActionOffset::Reference,
        ..EnvConfig::eval()
    };
    let mut absolute = eval_env(&h, &run);
    let mut relative = Env::new(h.clone(), run.clone(), offset, env_rng(0, 0)).unwrap();
    absolute.reset_at(0.3);
    relative.reset_at(0.3);
    // A zero correction is the clip's pose at the end of the step, which an absolute action
    // has to spell out: both characters move alike.
    let mut targets = [0.0f32; ACTION_DIM];
    for _ in 0..6 {
        absolute.reference_targets(absolute.motion_time() + absolute.policy_dt(), &mut targets);
        let a = absolute.step(&targets).unwrap();
        let r = relative.step(&[0.0; ACTION_DIM]).unwrap();
        assert_eq!(a.done, r.done);
        for (x, y) in absolute.data().qpos().iter().zip(relative.data().qpos()) {
            assert!((x - y).abs() < 1e-4, "{x} vs {y}");
        }
    }
    // And a zero absolute action is not a zero correction.
    relative.reset_at(0.3);
    absolute.reset_at(0.3);
    relative.step(&[0.0; ACTION_DIM]).unwrap();
    absolute.step(&[0.0; ACTION_DIM]).unwrap();
    let apart: f64 = absolute
        .data()
        .qpos()
        .iter()
        .zip(relative.data().qpos())
        .map(|(x, y)| (x - y).abs())
        .sum();
    assert!(apart > 1e-2, "{apart}");
}

#[test]
fn straying_from_the_reference_root_ends_the_episode_as_a_failure() {
    let h = humanoid();
    let clip = common::standing_clip(1.0, true);
    let config = EnvConfig {
        max_root_distance: Some(0.5),
        ..EnvConfig::eval()
    };
    let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
    let (mut qpos, qvel) = clip_state(&h, &clip, 0.0);
    let mut hold = [0.0f32; ACTION_DIM];
    env.reference_targets(0.0, &mut hold);
    // 0.4 m away: within the limit, the episode goes on.
    qpos[1] += 0.4;
    env.set_state(&qpos, &qvel, 0.0).unwrap();
    assert_eq!(env.step(&hold).unwrap().done, Done::No);
    // 0.6 m away (sideways and forward): a failure, not a time-out.
    qpos[0] += 0.45;
    env.set_state(&qpos, &qvel, 0.0).unwrap();
    assert_eq!(env.step(&hold).unwrap().done, Done::Failure);
    // Without the limit the same state goes on.
    let mut free = eval_env(&h, &clip);
    free.set_state(&qpos, &qvel, 0.0).unwrap();
    assert_eq!(free.step(&hold).unwrap().done, Done::No);
    for bad in [0.0, -1.0, f64::NAN] {
        let config = EnvConfig {
            max_root_distance: Some(bad),
            ..EnvConfig::default()
        };
        let message = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0))
            .unwrap_err()
            .to_string();
        assert!(message.contains("max_root_distance"), "{message}");
    }
}

/// The PD torque `kp·(ctrl − q) − kd·q̇` of actuator `act` in the state the last physics step
/// started from (`qvel_before`), with MuJoCo's actuator force as the proportional part.
fn pd_torque(env: &Env, act: usize, qvel_before: f64) -> (f64, f64) {
    let info = &env.humanoid().actuators()[act];
    let proportional = env.data().actuator_force()[act];
    (proportional, proportional - info.kd * qvel_before)
}

#[test]
fn the_torque_limit_bounds_the_whole_pd_torque_or_its_proportional_part() {
    let h = humanoid();
    let clip = common::standing_clip(1.0, true);
    let shoulder = h.joint(Joint::RightShoulder).actuators.start;
    let info = h.actuators()[shoulder].clone();
    let (qpos, qvel) = clip_state(&h, &clip, 0.0);
    let q = qpos[info.qpos];
    // One physics step from the standing pose with the shoulder moving at `velocity` and its
    // target `lead` radians from its angle: (proportional, total) torque of that step.
    let step = |limit, velocity: f64, lead: f64| {
        let config = EnvConfig {
            substeps: 1,
            torque_limit: limit,
            ..EnvConfig::eval()
        };
        let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
        let mut qvel = qvel.clone();
        qvel[info.qvel] = velocity;
        env.set_state(&qpos, &qvel, 0.0).unwrap();
        let mut targets = [0.0f32; ACTION_DIM];
        env.reference_targets(0.0, &mut targets);
        targets[shoulder] = (q + lead) as f32;
        env.step(&targets).unwrap();
        pd_torque(&env, shoulder, velocity)
    };
    // The shoulder swings down at 6 rad/s toward a target 2 rad ahead (inside its range):
    // the damping alone (kd·|q̇| = 240 N·m) is beyond the 100 N·m limit.
    // DeepMimic's limit: the whole torque is at the limit, pushing the swing on; the
    // proportional part alone is far beyond it, cancelling the damping.
    let (proportional, total) = step(TorqueLimit::Total, -6.0, -2.0);
    assert!((total + info.torque_limit).abs() < 1e-6, "total {total}");
    assert!(proportional < -info.torque_limit - 200.0, "{proportional}");
    // MuJoCo's actuator limit: the proportional part stops at the limit and the damping
    // brakes the swing with 140 N·m net.
    let (proportional, total) = step(TorqueLimit::Proportional, -6.0, -2.0);
    assert!(
        (proportional + info.torque_limit).abs() < 1e-6,
        "{proportional}"
    );
    assert!(total > 100.0, "total {total}");
    // Within the limit both leave the target alone: a target 1 mrad ahead at rest.
    for limit in [TorqueLimit::Total, TorqueLimit::Proportional] {
        let (proportional, _) = step(limit, 0.0, 1e-3);
        let expected = info.kp * (f64::from((q + 1e-3) as f32) - q);
        assert!(
            (proportional - expected).abs() < 1e-6,
            "{limit:?}: {proportional}"
        );
    }
}

#[test]
fn an_observed_clip_is_named_between_the_imitations_numbers_and_the_command() {
    let h = humanoid();
    let (Some(walk), Some(run)) = (load("walk"), load("run")) else {
        return;
    };
    let set = Arc::new(
        sim::MotionSet::new(vec![("walk".into(), walk, 1.0), ("run".into(), run, 1.0)]).unwrap(),
    );
    let config = |observe_clip| EnvConfig {
        observe_clip,
        steer: Some(sim::SteerConfig::default()),
        ..EnvConfig::default()
    };
    let make = |observe_clip| {
        Env::with_motions(h.clone(), set.clone(), config(observe_clip), env_rng(3, 0)).unwrap()
    };
    let (mut seen, mut unseen) = (make(true), make(false));
    assert_eq!(seen.obs_dim(), OBS_DIM + 2 + sim::STEER_OBS_DIM);
    assert_eq!(seen.clip_obs_range(), OBS_DIM..OBS_DIM + 2);
    assert_eq!(unseen.clip_obs_range(), OBS_DIM..OBS_DIM);
    let zeros = [0.0f32; ACTION_DIM];
    let mut clips_seen = [0; 2];
    for episode in 0..30 {
        seen.reset();
        unseen.reset();
        // Seeing the clip draws nothing: both environments play the same episodes.
        assert_eq!(seen.clip_index(), unseen.clip_index());
        for _ in 0..episode % 3 {
            seen.step(&zeros).unwrap();
            unseen.step(&zeros).unwrap();
        }
        seen.set_command(0.5).unwrap();
        unseen.set_command(0.5).unwrap();
        let (a, b) = (seen.observation(), unseen.observation());
        let one_hot: Vec<f32> = (0..2)
            .map(|i| f32::from(u8::from(i == seen.clip_index())))
            .collect();
        assert_eq!(a[OBS_DIM..OBS_DIM + 2], one_hot[..]);
        assert_eq!(a[..OBS_DIM], b[..OBS_DIM]);
        assert_eq!(
            a[OBS_DIM + 2..],
            b[OBS_DIM..],
            "the command follows the clips"
        );
        clips_seen[seen.clip_index()] += 1;
    }
    assert!(clips_seen.iter().all(|&n| n > 0), "{clips_seen:?}");

    // A restored snapshot names the snapshot's clip, not the one the environment had.
    seen.set_fixed_clip(Some(1)).unwrap();
    seen.step(&zeros).unwrap();
    let mut bytes = Vec::new();
    seen.write_snapshot(&mut bytes);
    let mut other = make(true);
    other.set_fixed_clip(Some(0)).unwrap();
    other.restore_snapshot(&mut bytes.as_slice()).unwrap();
    assert_eq!(other.observation(), seen.observation());
    assert_eq!(other.observation()[OBS_DIM..OBS_DIM + 2], [0.0, 1.0]);
}

#[test]
fn a_set_of_clips_starts_episodes_by_weight_and_samples_references_from_each() {
    let h = humanoid();
    let (Some(walk), Some(run)) = (load("walk"), load("run")) else {
        return;
    };
    let set = |w_walk: f64, w_run: f64| {
        Arc::new(
            sim::MotionSet::new(vec![
                ("walk".into(), walk.clone(), w_walk),
                ("run".into(), run.clone(), w_run),
            ])
            .unwrap(),
        )
    };
    let mut env = Env::with_motions(
        h.clone(),
        set(1.0, 3.0),
        EnvConfig::default(),
        env_rng(0, 0),
    )
    .unwrap();
    let mut runs = 0;
    for _ in 0..400 {
        env.reset();
        runs += env.clip_index();
        assert!(Arc::ptr_eq(
            env.clip(),
            env.motions().clip(env.clip_index())
        ));
    }
    assert!(
        (240..=360).contains(&runs),
        "run drawn {runs} of 400 times at weight 3/4"
    );

    // A fixed clip holds for every later episode; an index outside the set is refused.
    env.set_fixed_clip(Some(0)).unwrap();
    for _ in 0..20 {
        env.reset();
        assert_eq!(env.clip_index(), 0);
    }
    assert!(matches!(
        env.set_fixed_clip(Some(2)),
        Err(EnvError::Config { field: "clip", .. })
    ));

    // The episode's clip is part of the snapshot: a fresh environment continues on it.
    env.set_fixed_clip(Some(1)).unwrap();
    let zeros = [0.0f32; ACTION_DIM];
    env.step(&zeros).unwrap();
    let mut bytes = Vec::new();
    env.write_snapshot(&mut bytes);
    let mut other =
        Env::with_motions(h.clone(), set(1.0, 3.0), EnvConfig::eval(), env_rng(5, 5)).unwrap();
    assert_eq!(other.clip_index(), 0);
    other.restore_snapshot(&mut bytes.as_slice()).unwrap();
    assert_eq!(other.clip_index(), 1);
    assert_eq!(other.observation(), env.observation());

    // Reference samples of a set come from its clips by weight: the mean forward speed of the
    // root in the samples (AMP feature 7, the local root velocity's x) is that of the clip that
    // has all the weight, and halfway between the two at equal weights.
    const FORWARD_SPEED: usize = 7;
    let mean_speed = |sampler: &mut ReferenceSampler| {
        let mut rng = env_rng(1, 1);
        let samples = sampler.sample(&mut rng, 2000);
        samples
            .chunks_exact(AMP_OBS_DIM)
            .map(|row| f64::from(row[FORWARD_SPEED]))
            .sum::<f64>()
            / 2000.0
    };
    let dt = 1.0 / 30.0;
    let walk_only = mean_speed(&mut ReferenceSampler::new(h.clone(), walk.clone(), dt).unwrap());
    let run_only = mean_speed(&mut ReferenceSampler::new(h.clone(), run.clone(), dt).unwrap());
    assert!(
        run_only > walk_only + 1.5,
        "walk {walk_only} m/s, run {run_only} m/s"
    );
    let of_set = |w_walk, w_run| {
        mean_speed(&mut ReferenceSampler::with_motions(h.clone(), set(w_walk, w_run), dt).unwrap())
    };
    assert!((of_set(0.0, 1.0) - run_only).abs() < 0.1);
    assert!((of_set(1.0, 0.0) - walk_only).abs() < 0.1);
    let even = of_set(1.0, 1.0);
    assert!(
        (even - 0.5 * (walk_only + run_only)).abs() < 0.15,
        "{even} between {walk_only} and {run_only}"
    );
}

#[test]
fn two_parts_step_as_the_whole_vector_does() {
    let Some(walk) = load("walk") else { return };
    let config = VecEnvConfig {
        env: EnvConfig {
            episode_seconds: 1.0,
            ..EnvConfig::default()
        },
        num_envs: 5,
        seed: 3,
        threads: 1,
    };
    let mut whole = VecEnv::new(humanoid(), walk.clone(), config).unwrap();
    let mut split = VecEnv::new(humanoid(), walk, config).unwrap();
    let mut actions = vec![0.0f32; 5 * ACTION_DIM];
    let mut ended = 0;
    for step in 0..60 {
        for (i, row) in actions.chunks_exact_mut(ACTION_DIM).enumerate() {
            let env = &whole.envs()[i];
            env.reference_targets(env.motion_time() + env.policy_dt(), row);
            row[i % ACTION_DIM] += if step % 2 == 0 { 0.8 } else { -0.8 };
        }
        whole.step(&actions).unwrap();
        {
            let (mut a, mut b) = split.split_at_mut(2);
            assert_eq!((a.num_envs(), b.num_envs()), (2, 3));
            a.step(&actions[..2 * ACTION_DIM]).unwrap();
            b.step(&actions[2 * ACTION_DIM..]).unwrap();
            assert_eq!(b.rewards(), &whole.rewards()[2..]);
            assert!(b.dones() == &whole.dones()[2..]);
        }
        assert!(split.observations() == whole.observations(), "step {step}");
        assert!(split.terminal_observations() == whole.terminal_observations());
        assert!(split.amp_observations() == whole.amp_observations());
        assert!(split.rewards() == whole.rewards());
        assert!(split.dones() == whole.dones());
        assert!(split.pose_errors() == whole.pose_errors());
        assert!(split.episode_lengths() == whole.episode_lengths());
        assert!(split.terminal_root_positions() == whole.terminal_root_positions());
        ended += whole.dones().iter().filter(|d| d.is_done()).count();
    }
    assert!(ended >= 2, "only {ended} episodes ended");
    // A part refuses actions of another length, as the vector does.
    let (mut a, _) = split.split_at_mut(2);
    assert!(a.step(&actions).is_err());
}

/// The largest difference between two observations' and two AMP frames' entries.
fn largest_change(a: (&[f32], &[f32]), b: (&[f32], &[f32])) -> (f32, f32) {
    let most = |x: &[f32], y: &[f32]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max)
    };
    (most(a.0, b.0), most(a.1, b.1))
}

#[test]
fn a_lateral_heading_keeps_the_observation_whole_through_a_backward_flip() {
    let h = humanoid();
    let clip = common::standing_clip(1.0, true);
    let (qpos, qvel) = clip_state(&h, &clip, 0.0);
    // The root pitched back about its left (y) axis, 1° either side of its x axis pointing
    // straight up, 1.5 m up in the air, after a yaw of 30°.
    let pitched = |degrees: f64| {
        let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], 30f64.to_radians());
        let q = yaw * Quat::from_axis_angle([0.0, 1.0, 0.0], -degrees.to_radians());
        let mut state = qpos.clone();
        state[2] = 1.5;
        state[3..7].copy_from_slice(&q.to_array());
        state
    };
    let features = |axis: sim::HeadingAxis, state: &[f64]| {
        let config = EnvConfig {
            heading_axis: axis,
            ..EnvConfig::eval()
        };
        let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
        let obs = env.set_state(state, &qvel, 0.0).unwrap().to_vec();
        (obs, env.amp_frame().to_vec())
    };
    let change = |axis| {
        let (before, after) = (
            features(axis, &pitched(89.0)),
            features(axis, &pitched(91.0)),
        );
        largest_change((&before.0, &before.1), (&after.0, &after.1))
    };
    // Forward, the heading turns half round between the two: bodies a few tenths of a metre
    // from the root change sides in the observation.
    let (obs, amp) = change(sim::HeadingAxis::Forward);
    assert!(
        obs > 0.3 && amp > 0.3,
        "forward: observation {obs}, AMP frame {amp}"
    );
    // By the left axis, 2° of pitch move them by a few centimetres at most.
    let (obs, amp) = change(sim::HeadingAxis::Lateral);
    assert!(
        obs < 0.1 && amp < 0.1,
        "lateral: observation {obs}, AMP frame {amp}"
    );
    // Upright, the two axes give the same frame.
    let upright = pitched(0.0);
    let (forward, lateral) = (
        features(sim::HeadingAxis::Forward, &upright),
        features(sim::HeadingAxis::Lateral, &upright),
    );
    let (obs, amp) = largest_change((&forward.0, &forward.1), (&lateral.0, &lateral.1));
    assert!(
        obs < 1e-6 && amp < 1e-6,
        "upright: observation {obs}, AMP frame {amp}"
    );
}

#[test]
fn a_free_hinges_target_is_not_clamped_into_its_range() {
    // Standing clip, actions are the PD targets; right_shoulder_x (range [-3.14, 0.5]) is
    // asked for 1.2 rad for half a second.
    let clip = common::standing_clip(1.0, true);
    let reached = |limits: sim::JointLimits| {
        let h = Arc::new(Humanoid::new().unwrap().with_joint_limits(limits));
        let hinge = h
            .actuators()
            .iter()
            .position(|a| a.name == "right_shoulder_x")
            .unwrap();
        let mut env = eval_env(&h, &clip);
        let mut action = [0.0f32; ACTION_DIM];
        action[hinge] = 1.2;
        for _ in 0..15 {
            env.step(&action).unwrap();
        }
        env.data().qpos()[h.actuators()[hinge].qpos]
    };
    let held = reached(sim::JointLimits::Hinges);
    let free = reached(sim::JointLimits::DeepMimic);
    assert!(held < 0.55, "a limited shoulder reached {held} rad");
    assert!(
        free > 0.9,
        "a free shoulder's target was held back: {free} rad"
    );
}

#[test]
fn a_synced_reference_starts_each_cycle_at_the_character_and_keeps_the_clips_path_within_it() {
    // A standing clip of 1 s cycles; the character stands 0.6 m off the clip's root at 0.98 s,
    // so its first step (4 physics steps of 1/120 s) crosses into the second cycle.
    let h = humanoid();
    let clip = common::standing_clip(1.0, true);
    let env_with = |root_sync: sim::RootSync| {
        let config = EnvConfig {
            max_root_distance: Some(0.5),
            root_sync,
            ..EnvConfig::eval()
        };
        Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap()
    };
    let (mut qpos, qvel) = clip_state(&h, &clip, 0.98);
    let clip_root = [qpos[0], qpos[1]];
    qpos[0] += 0.6;
    let mut hold = [0.0f32; ACTION_DIM];
    let mut synced = env_with(sim::RootSync::Cycle);
    let mut unsynced = env_with(sim::RootSync::None);
    synced.reference_targets(0.98, &mut hold);
    for env in [&mut synced, &mut unsynced] {
        env.set_state(&qpos, &qvel, 0.98).unwrap();
    }
    // Within the first cycle the reference is the clip's, however far off the character is.
    assert_eq!(&synced.reference_data().qpos()[..2], &clip_root[..]);
    assert_eq!(synced.observation(), unsynced.observation());
    // The new cycle moves it onto the character, so the stray limit does not end the episode.
    assert_eq!(unsynced.step(&hold).unwrap().done, Done::Failure);
    assert_eq!(synced.step(&hold).unwrap().done, Done::No);
    let (character, reference) = (synced.data().qpos(), synced.reference_data().qpos());
    assert_eq!(&reference[..2], &character[..2]);
    assert_eq!(
        reference[2],
        unsynced.reference_data().qpos()[2],
        "the height stays the clip's"
    );
    // Distances travelled are still measured against the clip's own path.
    let clip_root = synced.clip_root_position();
    assert_eq!(&clip_root[..], &unsynced.reference_data().qpos()[..3]);
    // Through the rest of the cycle it moves as the clip does, from where it was moved to.
    let shift = [reference[0] - clip_root[0], reference[1] - clip_root[1]];
    assert!((shift[0] - 0.6).abs() < 0.05, "{shift:?}");
    for _ in 0..10 {
        assert_eq!(synced.step(&hold).unwrap().done, Done::No);
        let time = synced.motion_time();
        let (on_path, _) = clip_state(&h, &clip, time);
        let reference = synced.reference_data().qpos();
        assert_eq!(reference[0], on_path[0] + shift[0]);
        assert_eq!(reference[1], on_path[1] + shift[1]);
    }
}

#[test]
fn a_synced_environment_continues_exactly_from_its_snapshot() {
    let h = humanoid();
    let clip = common::standing_clip(0.5, true);
    let config = EnvConfig {
        root_sync: sim::RootSync::Cycle,
        ..EnvConfig::eval()
    };
    let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
    let (mut qpos, qvel) = clip_state(&h, &clip, 0.45);
    qpos[1] += 0.3;
    env.set_state(&qpos, &qvel, 0.45).unwrap();
    let mut action = [0.0f32; ACTION_DIM];
    env.reference_targets(0.45, &mut action);
    for _ in 0..3 {
        env.step(&action).unwrap();
    }
    // Past the cycle's end: the reference stands where the character was.
    assert!((env.reference_data().qpos()[1] - qpos[1]).abs() < 0.05);
    let mut bytes = Vec::new();
    env.write_snapshot(&mut bytes);
    let mut other = Env::new(h.clone(), clip.clone(), config, env_rng(7, 7)).unwrap();
    other.restore_snapshot(&mut bytes.as_slice()).unwrap();
    for _ in 0..20 {
        let (a, b) = (env.step(&action).unwrap(), other.step(&action).unwrap());
        assert_eq!(a.reward.to_bits(), b.reward.to_bits());
        assert_eq!(env.observation(), other.observation());
        assert_eq!(env.reference_data().qpos(), other.reference_data().qpos());
    }
    // Turned to the heading too, the same holds.
    let config = EnvConfig {
        root_sync: sim::RootSync::CycleHeading,
        ..EnvConfig::eval()
    };
    let mut turned = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
    qpos[3..7].copy_from_slice(&Quat::from_axis_angle([0.0, 0.0, 1.0], 0.4).to_array());
    turned.set_state(&qpos, &qvel, 0.45).unwrap();
    for _ in 0..3 {
        turned.step(&action).unwrap();
    }
    let mut bytes_turned = Vec::new();
    turned.write_snapshot(&mut bytes_turned);
    let mut again = Env::new(h.clone(), clip.clone(), config, env_rng(7, 7)).unwrap();
    again
        .restore_snapshot(&mut bytes_turned.as_slice())
        .unwrap();
    for _ in 0..20 {
        turned.step(&action).unwrap();
        again.step(&action).unwrap();
        assert_eq!(turned.observation(), again.observation());
    }
    // An unsynced environment's snapshot is shorter: a synced one refuses it, naming the cut.
    let mut plain = Vec::new();
    eval_env(&h, &clip).write_snapshot(&mut plain);
    assert_eq!(plain.len() + 24, bytes.len());
    let message = other
        .restore_snapshot(&mut plain.as_slice())
        .unwrap_err()
        .to_string();
    assert!(message.contains("cut short"), "{message}");
}

#[test]
fn a_vector_snapshot_of_other_settings_is_refused_naming_the_settings_that_lay_it_out() {
    let clip = common::standing_clip(0.5, true);
    let config = |root_sync| VecEnvConfig {
        env: EnvConfig {
            root_sync,
            ..EnvConfig::eval()
        },
        num_envs: 2,
        seed: 1,
        threads: 1,
    };
    let synced = VecEnv::new(humanoid(), clip.clone(), config(sim::RootSync::Cycle)).unwrap();
    let mut plain = VecEnv::new(humanoid(), clip.clone(), config(sim::RootSync::None)).unwrap();
    let before = plain.snapshot();
    let message = plain.restore(&synced.snapshot()).unwrap_err().to_string();
    assert!(message.contains("env.root_sync"), "{message}");
    assert_eq!(
        plain.snapshot(),
        before,
        "a refused snapshot changes nothing"
    );
    // The other way round the snapshot is short of the synced layout, and says so too.
    let mut synced = synced;
    let message = synced.restore(&before).unwrap_err().to_string();
    assert!(message.contains("env.root_sync"), "{message}");
}

#[test]
fn root_sync_is_refused_beside_steering() {
    let config = EnvConfig {
        root_sync: sim::RootSync::Cycle,
        steer: Some(sim::SteerConfig::default()),
        ..EnvConfig::default()
    };
    let message = Env::new(
        humanoid(),
        common::standing_clip(1.0, true),
        config,
        env_rng(0, 0),
    )
    .unwrap_err()
    .to_string();
    assert!(message.contains("root_sync"), "{message}");
}

#[test]
fn a_heading_synced_reference_turns_its_cycle_to_the_characters_heading() {
    // A standing pose that glides 1 m along +x each 1 s cycle; the character stands 0.5 m to
    // its left, turned 30° to the left, at 0.98 s.
    let h = humanoid();
    let standing = common::standing_clip(1.0, true);
    let mut start = standing.frames()[0];
    let mut end = start;
    start.root_pos[0] = 0.0;
    end.root_pos[0] = 1.0;
    let clip =
        Arc::new(Clip::from_frames("gliding", sim::LoopMode::Wrap, vec![start, end], 1.0).unwrap());
    let turn = 30f64.to_radians();
    let (mut qpos, qvel) = clip_state(&h, &clip, 0.98);
    qpos[1] += 0.5;
    qpos[3..7].copy_from_slice(&Quat::from_axis_angle([0.0, 0.0, 1.0], turn).to_array());
    let run = |root_sync: sim::RootSync| {
        let config = EnvConfig {
            root_sync,
            ..EnvConfig::eval()
        };
        let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
        env.set_state(&qpos, &qvel, 0.98).unwrap();
        let mut hold = [0.0f32; ACTION_DIM];
        env.reference_targets(0.98, &mut hold);
        env.step(&hold).unwrap();
        let q = env.data().qpos();
        let character = ([q[0], q[1]], Quat::new(q[3], q[4], q[5], q[6]).heading());
        let synced_at = env.clip_root_position();
        let mut rows = Vec::new();
        for _ in 0..10 {
            env.step(&hold).unwrap();
            let r = env.reference_data();
            let rot = Quat::new(r.qpos()[3], r.qpos()[4], r.qpos()[5], r.qpos()[6]);
            let clip_root = env.clip_root_position();
            rows.push((
                [r.qpos()[0], r.qpos()[1]],
                rot.heading(),
                [r.qvel()[0], r.qvel()[1]],
                [clip_root[0] - synced_at[0], clip_root[1] - synced_at[1]],
            ));
        }
        (character, rows)
    };
    let ((character, turn), rows) = run(sim::RootSync::CycleHeading);
    assert!(
        (turn - 30f64.to_radians()).abs() < 0.01,
        "the character turned {turn}"
    );
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    for (position, heading, velocity, along_clip) in &rows {
        assert!(close(*heading, turn), "heading {heading}");
        // The clip's path from the sync, turned as the character, from where it was.
        let (sin, cos) = turn.sin_cos();
        let expected = [
            character[0] + cos * along_clip[0] - sin * along_clip[1],
            character[1] + sin * along_clip[0] + cos * along_clip[1],
        ];
        assert!(close(position[0], expected[0]) && close(position[1], expected[1]));
        // At the clip's speed, along the character's heading.
        assert!(
            close(velocity[0], cos) && close(velocity[1], sin),
            "{velocity:?}"
        );
    }
    assert!(rows.last().unwrap().3[0] > 0.3, "the clip moved on");
    // Position alone keeps the clip's heading and direction.
    let (_, rows) = run(sim::RootSync::Cycle);
    for (_, heading, velocity, _) in &rows {
        assert!(close(*heading, 0.0) && close(velocity[0], 1.0) && close(velocity[1], 0.0));
    }
}

/// A clip of a standing pose whose first second glides 1 m along +x and whose second second
/// stands still; it does not loop. Started in its first second, a character held to it with
/// a 0.2 m stray limit strays (or falls) at once; started in its second, it stands to the end.
fn glide_then_stand() -> Arc<Clip> {
    let start = common::standing_clip(1.0, false).frames()[0];
    let mut end = start;
    end.root_pos[0] = 1.0;
    Arc::new(
        Clip::from_frames(
            "glide-then-stand",
            sim::LoopMode::None,
            vec![start, end, end],
            1.0,
        )
        .unwrap(),
    )
}

fn fall_weighted() -> EnvConfig {
    EnvConfig {
        start_sampling: sim::StartSampling::FallWeighted,
        max_root_distance: Some(0.2),
        ..EnvConfig::default()
    }
}

/// Runs `episodes` episodes holding the reference's pose; returns each one's start time and
/// whether it failed.
fn hold_reference_episodes(env: &mut Env, episodes: usize) -> Vec<(f64, bool)> {
    let mut targets = [0.0f32; ACTION_DIM];
    let mut ends = Vec::new();
    env.reset();
    while ends.len() < episodes {
        let start = env.start_time();
        env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
        let done = env.step(&targets).unwrap().done;
        if done.is_done() {
            ends.push((start, done == Done::Failure));
            env.reset();
        }
    }
    ends
}

#[test]
fn fall_weighted_starts_move_toward_the_stretch_whose_starts_fall() {
    let clip = glide_then_stand();
    let mut env = Env::new(humanoid(), clip.clone(), fall_weighted(), env_rng(3, 0)).unwrap();
    let before = env.start_probabilities(0).unwrap();
    assert_eq!(before.len(), 20, "bins of 0.1 s over 2 s");
    assert!(
        before.iter().all(|&p| (p - 0.05).abs() < 1e-12),
        "{before:?}"
    );
    let ends = hold_reference_episodes(&mut env, 400);
    let (early, late): (Vec<_>, Vec<_>) = ends.iter().partition(|(t, _)| *t < 1.0);
    // The clip does what its doc says: starts in the glide fail, starts in the stand do not.
    let rate = |v: &[&(f64, bool)]| v.iter().filter(|e| e.1).count() as f64 / v.len() as f64;
    assert!(
        rate(&early) > 0.9 && rate(&late) < 0.1,
        "{} {}",
        rate(&early),
        rate(&late)
    );
    let after = env.start_probabilities(0).unwrap();
    assert!((after.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    let glide: f64 = after[..10].iter().sum();
    // Half uniform (0.25 to the glide) and nearly all the weighted half: near 0.7 in all.
    assert!(
        glide > 0.65,
        "the glide's share of starts is {glide}: {after:?}"
    );
    // And the draws follow: the last 200 episodes start in the glide far more than half the time.
    let share = ends[200..].iter().filter(|(t, _)| *t < 1.0).count() as f64 / 200.0;
    assert!(share > 0.6, "{share} of the last starts were in the glide");
    assert!(ends.iter().all(|(t, _)| (0.0..2.0).contains(t)));
}

#[test]
fn uniform_starts_keep_no_counts_and_weighted_ones_resume_exactly() {
    let clip = glide_then_stand();
    let uniform = Env::new(
        humanoid(),
        clip.clone(),
        EnvConfig::default(),
        env_rng(3, 0),
    )
    .unwrap();
    assert_eq!(uniform.start_probabilities(0), None);
    let config = VecEnvConfig {
        env: fall_weighted(),
        num_envs: 2,
        seed: 5,
        threads: 1,
    };
    let mut a = VecEnv::new(humanoid(), clip.clone(), config).unwrap();
    let mut targets = vec![0.0f32; 2 * ACTION_DIM];
    let mut hold = |envs: &mut VecEnv, steps: usize| -> Vec<f64> {
        let mut starts = Vec::new();
        for _ in 0..steps {
            for (i, env) in envs.envs().iter().enumerate() {
                let row = &mut targets[i * ACTION_DIM..(i + 1) * ACTION_DIM];
                env.reference_targets(env.motion_time() + env.policy_dt(), row);
            }
            envs.step(&targets).unwrap();
            starts.extend(envs.envs().iter().map(Env::start_time));
        }
        starts
    };
    hold(&mut a, 300);
    let weights = a.envs()[0].start_probabilities(0).unwrap();
    assert!(
        weights.iter().any(|&p| (p - 0.05).abs() > 0.01),
        "counts were kept: {weights:?}"
    );
    let snapshot = a.snapshot();
    let mut b = VecEnv::new(humanoid(), clip.clone(), config).unwrap();
    b.restore(&snapshot).unwrap();
    assert_eq!(b.envs()[0].start_probabilities(0).unwrap(), weights);
    assert_eq!(
        hold(&mut a, 200),
        hold(&mut b, 200),
        "the same starts after the resume"
    );
    assert_eq!(a.snapshot(), b.snapshot());
    // A snapshot with counts does not fit an environment that keeps none, and says why.
    let mut plain = VecEnv::new(
        humanoid(),
        clip,
        VecEnvConfig {
            env: EnvConfig {
                max_root_distance: Some(0.2),
                ..EnvConfig::default()
            },
            ..config
        },
    )
    .unwrap();
    let message = plain.restore(&snapshot).unwrap_err().to_string();
    assert!(message.contains("env.start_sampling"), "{message}");
}
