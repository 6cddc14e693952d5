//! Steering: the reference's path turns to the command at the stated rate and keeps the
//! clip's speed, the command is in the observation where documented, and a steered
//! environment's snapshot continues bit for bit.

mod common;

use std::f64::consts::PI;
use std::sync::Arc;

use sim::env::env_rng;
use sim::env::{AMP_FRAME_DIM, AMP_OBS_DIM, ReferenceSampler};
use sim::math::{Quat, wrap_angle};
use sim::{
    ACTION_DIM, Clip, Commands, Env, EnvConfig, EnvError, Humanoid, OBS_DIM, STEER_OBS_DIM,
    SteerConfig,
};

fn humanoid() -> Arc<Humanoid> {
    Arc::new(Humanoid::new().expect("the embedded model loads"))
}

fn jog() -> Option<Arc<Clip>> {
    common::clip_path("jog").map(|p| Arc::new(Clip::from_path(p).expect("clip loads")))
}

/// An evaluation environment (episodes from the clip's start) that never ends early, so the
/// reference can be followed whatever the character does.
fn env_of(h: &Arc<Humanoid>, clip: &Arc<Clip>, steer: Option<SteerConfig>, seed: u64) -> Env {
    let config = EnvConfig {
        early_termination: false,
        episode_seconds: 60.0,
        steer,
        ..EnvConfig::eval()
    };
    Env::new(h.clone(), clip.clone(), config, env_rng(seed, 0)).unwrap()
}

fn external() -> SteerConfig {
    SteerConfig {
        commands: Commands::External,
        ..SteerConfig::default()
    }
}

fn reference_root(env: &Env) -> ([f64; 2], f64) {
    let q = env.reference_data().qpos();
    let yaw = Quat::new(q[3], q[4], q[5], q[6]).normalized().heading();
    ([q[0], q[1]], yaw)
}

#[test]
fn the_reference_turns_to_the_command_at_the_turn_rate_and_keeps_the_clips_speed() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    // Upright, the rate of turn starts and stops at once (banked: the next test).
    let upright = SteerConfig {
        bank: false,
        ..external()
    };
    let mut steered = env_of(&h, &clip, Some(upright), 0);
    let mut plain = env_of(&h, &clip, None, 0);
    assert_eq!(steered.obs_dim(), OBS_DIM + STEER_OBS_DIM);
    assert_eq!(plain.obs_dim(), OBS_DIM);
    // A reset starts on the clip itself.
    assert_eq!(
        steered.reference_data().qpos(),
        plain.reference_data().qpos()
    );
    steered.set_command(90f64.to_radians()).unwrap();
    let zeros = [0.0f32; ACTION_DIM];
    let rate = 90f64.to_radians() / 30.0;
    let (mut steered_path, mut clip_path) = (0.0, 0.0);
    let (mut last_steered, _) = reference_root(&steered);
    let (mut last_plain, _) = reference_root(&plain);
    for step in 1..=60u32 {
        steered.step(&zeros).unwrap();
        plain.step(&zeros).unwrap();
        let (at, yaw) = reference_root(&steered);
        let (plain_at, plain_yaw) = reference_root(&plain);
        // The turn grows by the rate each step until it reaches the command, after 1 s.
        let turn = (f64::from(step) * rate).min(PI / 2.0);
        let turned = wrap_angle(yaw - plain_yaw);
        assert!(
            (turned - turn).abs() < 1e-9,
            "step {step}: the reference faces {turned} rad from the clip's way, expected {turn}"
        );
        let steering = steered.steering().expect("steered");
        assert!((steering.turn() - turn).abs() < 1e-12);
        steered_path += (at[0] - last_steered[0]).hypot(at[1] - last_steered[1]);
        clip_path += (plain_at[0] - last_plain[0]).hypot(plain_at[1] - last_plain[1]);
        (last_steered, last_plain) = (at, plain_at);
        // Poses are the clip's: only the root turns.
        assert_eq!(
            steered.reference_data().qpos()[7..],
            plain.reference_data().qpos()[7..]
        );
    }
    assert!(
        (steered_path - clip_path).abs() < 1e-9 * clip_path.max(1.0),
        "the steered reference travelled {steered_path} m, the clip {clip_path} m"
    );
    assert!(clip_path > 1.0, "two seconds of jog cover {clip_path} m");
    // After the turn the reference travels 90° from the clip's direction.
    let (before, _) = reference_root(&steered);
    let (plain_before, _) = reference_root(&plain);
    for _ in 0..(clip.duration() * 30.0).round() as usize {
        steered.step(&zeros).unwrap();
        plain.step(&zeros).unwrap();
    }
    let (after, _) = reference_root(&steered);
    let (plain_after, _) = reference_root(&plain);
    let travelled = (after[1] - before[1]).atan2(after[0] - before[0]);
    let clip_way = (plain_after[1] - plain_before[1]).atan2(plain_after[0] - plain_before[0]);
    let off = wrap_angle(travelled - clip_way);
    assert!(
        (off - PI / 2.0).abs() < 0.02,
        "over a cycle the reference travelled {off} rad from the clip's way"
    );
}

#[test]
fn a_banked_reference_leans_into_its_turn_and_comes_upright_at_the_command() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    assert!(external().bank, "steering banks by default");
    let mut steered = env_of(&h, &clip, Some(external()), 0);
    let mut plain = env_of(&h, &clip, None, 0);
    steered.set_command(90f64.to_radians()).unwrap();
    let zeros = [0.0f32; ACTION_DIM];
    let dt = 1.0 / 30.0;
    let speed = clip.speed();
    let most_change = sim::env::BANK_LEAN_RATE * 9.81 / speed * dt;
    let (mut last_rate, mut deepest) = (0.0, 0.0f64);
    for step in 1..=90u32 {
        steered.step(&zeros).unwrap();
        plain.step(&zeros).unwrap();
        let steering = steered.steering().expect("steered");
        let (turn, rate) = (steering.turn(), steering.turn_velocity());
        // The rate of turn comes on and goes off gradually (the step that lands on the
        // command slowing by up to a quarter more), never past the turn rate.
        assert!(
            (rate - last_rate).abs() <= 1.25 * most_change,
            "step {step}: the rate of turn jumped from {last_rate} to {rate} rad/s"
        );
        assert!(
            rate >= 0.0 && rate <= 90f64.to_radians() + 1e-9,
            "step {step}: {rate}"
        );
        last_rate = rate;
        // The reference is the upright turned clip leant by atan(v·ω/g) about the floor below
        // its root, toward the inside of the turn (left).
        let lean = sim::env::bank_angle(speed, rate);
        deepest = deepest.max(lean);
        let (q, p) = (
            steered.reference_data().qpos(),
            plain.reference_data().qpos(),
        );
        let direction = steering.reference_direction();
        let tilt = Quat::from_axis_angle([direction.cos(), direction.sin(), 0.0], -lean);
        let upright = Quat::from_axis_angle([0.0, 0.0, 1.0], turn)
            * Quat::new(p[3], p[4], p[5], p[6]).normalized();
        let root = Quat::new(q[3], q[4], q[5], q[6]);
        assert!(
            root.angle_to(tilt * upright) < 1e-9,
            "step {step}: the root is {} rad from the leant turned clip's",
            root.angle_to(tilt * upright)
        );
        assert!(
            (q[2] - p[2] * lean.cos()).abs() < 1e-9,
            "step {step}: height"
        );
        let up = root.rotate([0.0, 0.0, 1.0]);
        let left = [-direction.sin(), direction.cos()];
        let upright_up = upright.rotate([0.0, 0.0, 1.0]);
        let inwards = |u: [f64; 3]| u[0] * left[0] + u[1] * left[1];
        assert!(
            inwards(up) - inwards(upright_up) >= -1e-12,
            "step {step}: leans outwards"
        );
        assert_eq!(q[7..], p[7..], "step {step}: the joints are the clip's");
    }
    // At jog's speed and 90°/s the lean reaches atan(2.8·π/2 / 9.81), about 24°; by 3 s the
    // reference has reached the command and stands upright again.
    let full = sim::env::bank_angle(speed, 90f64.to_radians());
    assert!((deepest - full).abs() < 1e-9, "{deepest} against {full}");
    assert!(full.to_degrees() > 20.0 && full.to_degrees() < 28.0);
    let steering = steered.steering().expect("steered");
    assert_eq!(steering.turn(), 90f64.to_radians());
    assert_eq!(steering.turn_velocity(), 0.0);
}

#[test]
fn the_command_is_in_the_observation_after_the_imitations_numbers() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    let mut env = env_of(&h, &clip, Some(external()), 0);
    let zeros = [0.0f32; ACTION_DIM];
    for command in [0.0f64, 1.0, -2.5] {
        env.set_command(command).unwrap();
        env.step(&zeros).unwrap();
        let q = env.data().qpos();
        let root_yaw = Quat::new(q[3], q[4], q[5], q[6]).normalized().heading();
        let commanded = env.steering().unwrap().commanded_direction();
        let obs = env.observation();
        assert_eq!(obs.len(), OBS_DIM + 2);
        let relative = commanded - root_yaw;
        assert!((f64::from(obs[OBS_DIM]) - relative.cos()).abs() < 1e-6);
        assert!((f64::from(obs[OBS_DIM + 1]) - relative.sin()).abs() < 1e-6);
    }
    // An environment that is not steered has no command to set.
    let mut plain = env_of(&h, &clip, None, 0);
    assert!(matches!(
        plain.set_command(1.0),
        Err(EnvError::Config { field: "steer", .. })
    ));
    assert!(matches!(
        env.set_command(f64::NAN),
        Err(EnvError::Config {
            field: "command",
            ..
        })
    ));
}

#[test]
fn a_step_reports_the_angle_between_the_roots_velocity_and_the_command() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    let mut env = env_of(&h, &clip, Some(external()), 0);
    let zeros = [0.0f32; ACTION_DIM];
    let mut errors = Vec::new();
    for step in 0..20 {
        // Along the clip, then a quarter turn left: the character is still going the old way.
        if step == 10 {
            env.set_command(PI / 2.0).unwrap();
        }
        let outcome = env.step(&zeros).unwrap();
        let v = env.data().qvel();
        let travelled = v[1].atan2(v[0]);
        let commanded = env.steering().unwrap().commanded_direction();
        let expected = wrap_angle(commanded - travelled).abs().to_degrees();
        assert!(
            (f64::from(outcome.heading_error_deg) - expected).abs() < 1e-3,
            "step {step}: {} against {expected}",
            outcome.heading_error_deg
        );
        errors.push(outcome.heading_error_deg);
    }
    let mean = |e: &[f32]| e.iter().sum::<f32>() / e.len() as f32;
    assert!(mean(&errors[..10]) < 30.0, "{errors:?}");
    assert!(mean(&errors[10..]) > 60.0, "{errors:?}");
    let mut plain = env_of(&h, &clip, None, 0);
    assert_eq!(plain.step(&zeros).unwrap().heading_error_deg, 0.0);
}

#[test]
fn a_steered_snapshot_continues_bit_for_bit() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    for recenter in [false, true] {
        snapshot_continues_bit_for_bit(&h, &clip, recenter);
    }
}

fn snapshot_continues_bit_for_bit(h: &Arc<Humanoid>, clip: &Arc<Clip>, recenter: bool) {
    // Training's random commands, every 0.5–1 s, so several fall inside the run.
    let steer = SteerConfig {
        interval: [0.5, 1.0],
        recenter,
        ..SteerConfig::default()
    };
    let config = EnvConfig {
        steer: Some(steer),
        ..EnvConfig::default()
    };
    let mut env = Env::new(h.clone(), clip.clone(), config, env_rng(3, 1)).unwrap();
    let mut rng = env_rng(9, 9);
    let mut action = || -> Vec<f32> {
        use rand::RngExt;
        (0..ACTION_DIM)
            .map(|_| rng.random_range(-0.2f32..0.2))
            .collect()
    };
    let actions: Vec<Vec<f32>> = (0..120).map(|_| action()).collect();
    let run = |env: &mut Env, actions: &[Vec<f32>]| -> Vec<(Vec<f32>, f32, f64)> {
        actions
            .iter()
            .map(|a| {
                let out = env.step(a).unwrap();
                if out.done.is_done() {
                    env.reset();
                }
                (
                    env.observation().to_vec(),
                    out.reward,
                    env.steering().unwrap().command(),
                )
            })
            .collect()
    };
    run(&mut env, &actions[..40]);
    let mut bytes = Vec::new();
    env.write_snapshot(&mut bytes);
    let expected = run(&mut env, &actions[40..]);
    let commands: std::collections::BTreeSet<u64> =
        expected.iter().map(|(_, _, c)| c.to_bits()).collect();
    assert!(
        commands.len() >= 3,
        "{} commands in 80 steps",
        commands.len()
    );
    let mut other = Env::new(h.clone(), clip.clone(), config, env_rng(0, 0)).unwrap();
    other.restore_snapshot(&mut bytes.as_slice()).unwrap();
    let got = run(&mut other, &actions[40..]);
    assert_eq!(got, expected);
    // A steered snapshot is longer than a plain one: a plain environment refuses it whole.
    let mut plain = Env::new(h.clone(), clip.clone(), EnvConfig::default(), env_rng(0, 0)).unwrap();
    let mut rest = bytes.as_slice();
    plain.restore_snapshot(&mut rest).unwrap();
    assert!(!rest.is_empty(), "the steering state is left unread");
}

#[test]
fn a_recentring_command_restarts_the_path_at_the_character() {
    let Some(clip) = jog() else { return };
    let h = humanoid();
    let recentring = SteerConfig {
        recenter: true,
        ..external()
    };
    let mut envs = [
        env_of(&h, &clip, Some(external()), 0),
        env_of(&h, &clip, Some(recentring), 0),
    ];
    let character_root = |env: &Env| [env.data().qpos()[0], env.data().qpos()[1]];
    let gap = |env: &Env| {
        let (r, c) = (reference_root(env).0, character_root(env));
        (r[0] - c[0]).hypot(r[1] - c[1])
    };
    // With zero actions the character stays behind a jog that runs on.
    for env in &mut envs {
        for _ in 0..30 {
            env.step(&[0.0; ACTION_DIM]).unwrap();
        }
        assert!(gap(env) > 1.0, "{}", gap(env));
    }
    for env in &mut envs {
        env.set_command(90f64.to_radians()).unwrap();
    }
    assert!(gap(&envs[0]) > 1.0, "without recentring the lag stays");
    assert!(gap(&envs[1]) < 1e-9, "{}", gap(&envs[1]));
    // The observation sees the restarted path at once: the reference's offset changed.
    assert_ne!(envs[0].observation(), envs[1].observation());
    // Then the path runs on from there at the clip's pace, turning as the other does.
    let before = [reference_root(&envs[0]), reference_root(&envs[1])];
    for env in &mut envs {
        for _ in 0..15 {
            env.step(&[0.0; ACTION_DIM]).unwrap();
        }
    }
    let moved = |i: usize| {
        let (a, b) = (before[i].0, reference_root(&envs[i]).0);
        [b[0] - a[0], b[1] - a[1]]
    };
    let (m0, m1) = (moved(0), moved(1));
    assert!((m0[0] - m1[0]).abs() < 1e-9 && (m0[1] - m1[1]).abs() < 1e-9);
    assert!((reference_root(&envs[0]).1 - reference_root(&envs[1]).1).abs() < 1e-9);
    // An unchanged command restarts nothing.
    let held = gap(&envs[1]);
    envs[1].set_command(90f64.to_radians()).unwrap();
    assert_eq!(gap(&envs[1]), held);
}

/// Where the root's angular velocity about the vertical is in an AMP frame: after the height
/// (1), the root's tilt (6) and its linear velocity (3), the angular velocity's z.
const YAW_RATE_INDEX: usize = 1 + 6 + 3 + 2;

#[test]
fn the_discriminators_turning_samples_differ_from_the_clips_by_the_yaw_rate_alone() {
    let Some(clip) = jog() else { return };
    let mut sampler = ReferenceSampler::new(humanoid(), clip.clone(), 1.0 / 30.0).unwrap();
    let (mut plain, mut turning) = (vec![0f32; AMP_OBS_DIM], vec![0f32; AMP_OBS_DIM]);
    for (time, yaw_rate) in [(0.1, 1.2), (0.37, -0.8), (0.55, PI / 2.0)] {
        sampler.write_sample(time, &mut plain);
        sampler.write_turning_sample(time, yaw_rate, &mut turning);
        for k in 0..AMP_OBS_DIM {
            let expected = if k % AMP_FRAME_DIM == YAW_RATE_INDEX {
                plain[k] + yaw_rate as f32
            } else {
                plain[k]
            };
            assert!(
                (turning[k] - expected).abs() < 1e-5,
                "t {time}, feature {k}: {} vs {expected}",
                turning[k]
            );
        }
    }
    // Drawn samples turn at rates spread over ±the largest: their yaw rates spread wider
    // than the clip's by about that uniform's spread (max/√3).
    let spread = |sampler: &mut ReferenceSampler| {
        let mut rng = env_rng(3, 0);
        let rows = sampler.sample(&mut rng, 2000);
        let rates: Vec<f64> = rows
            .chunks(AMP_OBS_DIM)
            .map(|r| f64::from(r[YAW_RATE_INDEX]))
            .collect();
        let mean = rates.iter().sum::<f64>() / rates.len() as f64;
        (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / rates.len() as f64).sqrt()
    };
    // Banked, a turning sample leans too: its root lower by the lean's cosine, its joints
    // and the unturned samples unchanged.
    let mut banked = ReferenceSampler::new(humanoid(), clip.clone(), 1.0 / 30.0).unwrap();
    banked.set_turning(Some(3.0), true);
    let mut leant = vec![0f32; AMP_OBS_DIM];
    for (time, yaw_rate) in [(0.1, 1.2), (0.37, -0.8)] {
        sampler.write_turning_sample(time, yaw_rate, &mut turning);
        banked.write_turning_sample(time, yaw_rate, &mut leant);
        let lean = sim::env::bank_angle(clip.speed(), yaw_rate);
        for frame in [0, AMP_FRAME_DIM] {
            let expected = f64::from(turning[frame]) * lean.cos();
            assert!(
                (f64::from(leant[frame]) - expected).abs() < 1e-5,
                "t {time}: height"
            );
            let joints = frame + YAW_RATE_INDEX + 1..frame + AMP_FRAME_DIM - 12;
            assert_eq!(leant[joints.clone()], turning[joints], "t {time}: joints");
        }
        assert!(leant != turning, "t {time}: the sample did not lean");
        banked.write_turning_sample(time, 0.0, &mut leant);
        sampler.write_sample(time, &mut plain);
        assert_eq!(
            leant, plain,
            "t {time}: a sample that does not turn does not lean"
        );
    }
    let clip_spread = spread(&mut sampler);
    sampler.set_turning(Some(3.0), false);
    let turning_spread = spread(&mut sampler);
    let expected = clip_spread.hypot(3.0 / 3f64.sqrt());
    assert!(
        (turning_spread - expected).abs() < 0.1 * expected,
        "spread {turning_spread} against {expected} (the clip's {clip_spread})"
    );
}
