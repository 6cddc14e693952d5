//! What counts as a fall: the three rules, measured on the clips they are for.

mod common;

use std::sync::Arc;

use sim::env::{FallBodies, FallContact, clip_floor_clearance, fall_bodies};
use sim::{
    ActionOffset, Clip, Done, Env, EnvConfig, Humanoid, ResetMode, env::env_rng,
    motions::SHIPPED_CLIPS,
};

/// The names of the bodies a rule makes falls, in body order.
fn names(humanoid: &Humanoid, falls: &FallBodies) -> Vec<String> {
    (0..falls.len())
        .filter(|&b| falls[b])
        .map(|b| humanoid.body_name(b).unwrap().to_owned())
        .collect()
}

#[test]
fn locomotion_clips_keep_the_non_foot_rule() {
    let humanoid = Humanoid::new().unwrap();
    let jog = SHIPPED_CLIPS[0].clip().unwrap();
    let mut clips = vec![("jog".to_owned(), jog)];
    for name in ["walk", "run"] {
        if let Some(path) = common::clip_path(name) {
            clips.push((name.to_owned(), Clip::from_path(path).unwrap()));
        }
    }
    for (name, clip) in &clips {
        let non_foot = fall_bodies(&humanoid, clip, FallContact::NonFoot);
        assert_eq!(
            fall_bodies(&humanoid, clip, FallContact::Clip),
            non_foot,
            "{name}"
        );
        // 13 bodies, everything but the world and the two feet.
        assert_eq!(non_foot.iter().filter(|&&f| f).count(), 13, "{name}");
        // The feet stand on the floor; the nearest other body, a shin, stays above the margin.
        let clearance = clip_floor_clearance(&humanoid, clip);
        for foot in humanoid.foot_bodies() {
            assert!(clearance[foot] < 0.01, "{name}: {}", clearance[foot]);
        }
        let nearest_other = (1..clearance.len())
            .filter(|b| !humanoid.foot_bodies().contains(b))
            .map(|b| clearance[b])
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest_other > sim::env::CLIP_CONTACT_MARGIN + 0.015,
            "{name}: {nearest_other}"
        );
    }
}

#[test]
fn deepmimic_rule_is_root_chest_and_neck() {
    let humanoid = Humanoid::new().unwrap();
    let jog = SHIPPED_CLIPS[0].clip().unwrap();
    let falls = fall_bodies(&humanoid, &jog, FallContact::DeepMimic);
    assert_eq!(names(&humanoid, &falls), ["root", "chest", "neck"]);
}

#[test]
fn acrobatic_clips_let_the_bodies_they_put_down_touch() {
    let humanoid = Humanoid::new().unwrap();
    let cartwheel = common::wheel_clip("cartwheel");
    let falls = fall_bodies(&humanoid, &cartwheel, FallContact::Clip);
    let allowed: Vec<&str> = ["right_wrist", "left_wrist"].to_vec();
    let expected: Vec<String> = names(
        &humanoid,
        &fall_bodies(&humanoid, &cartwheel, FallContact::NonFoot),
    )
    .into_iter()
    .filter(|n| !allowed.contains(&n.as_str()))
    .collect();
    assert_eq!(names(&humanoid, &falls), expected);

    // A roll lays its back and shoulders down, but not its knees or hips.
    let roll = common::wheel_clip("roll");
    let falls = names(&humanoid, &fall_bodies(&humanoid, &roll, FallContact::Clip));
    for down in ["root", "chest", "neck", "right_shoulder"] {
        assert!(!falls.iter().any(|n| n == down), "{down} in {falls:?}");
    }
    for up in ["right_hip", "left_hip", "right_knee", "left_knee"] {
        assert!(falls.iter().any(|n| n == up), "{up} not in {falls:?}");
    }
}

/// The cartwheel from the frame where its hands are lowest: with the non-foot rule the hands'
/// contact ends the episode at once, with the clip's rule the episode goes on.
#[test]
fn a_planted_hand_ends_a_cartwheel_only_under_the_non_foot_rule() {
    let humanoid = Arc::new(Humanoid::new().unwrap());
    let cartwheel = Arc::new(common::wheel_clip("cartwheel"));
    let wrist = humanoid.body_id("right_wrist").unwrap();
    // The frame where the right hand is lowest, relative to the frame's lowest point.
    let mut data = humanoid.new_data();
    let mut bottoms = vec![0.0; humanoid.model().nbody() as usize];
    let (frame, _) = cartwheel
        .frames()
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            pose.write_qpos(&humanoid, data.qpos_mut());
            data.kinematics();
            humanoid.body_bottoms(&data, &mut bottoms);
            (i, bottoms[wrist] - humanoid.lowest_point(&data))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let time = cartwheel.frame_times()[frame];
    let steps = |rule: FallContact| {
        let config = EnvConfig {
            reset_mode: ResetMode::ClipStart,
            action_offset: ActionOffset::Reference,
            fall_contact: rule,
            ..EnvConfig::default()
        };
        let mut env = Env::new(humanoid.clone(), cartwheel.clone(), config, env_rng(0, 0)).unwrap();
        env.reset_at(time);
        let action = [0.0f32; sim::ACTION_DIM];
        let step = (1..=3)
            .find(|_| env.step(&action).unwrap().done == Done::Failure)
            .unwrap_or(0);
        (step, env.last_failure().map(|f| f.describe(&humanoid)))
    };
    let (step, cause) = steps(FallContact::NonFoot);
    assert_eq!(step, 1, "the hand's contact is a fall");
    let cause = cause.expect("a failure says why");
    assert!(cause.ends_with("_wrist"), "the fall names a hand: {cause}");
    assert_eq!(steps(FallContact::Clip), (0, None), "the hand may touch");
}

/// A root kept farther from the reference's than the stray limit ends the episode as
/// `strayed`, not as a contact.
#[test]
fn a_strayed_root_is_named_as_the_cause() {
    let humanoid = Arc::new(Humanoid::new().unwrap());
    let cartwheel = Arc::new(common::wheel_clip("cartwheel"));
    let config = EnvConfig {
        reset_mode: ResetMode::ClipStart,
        action_offset: ActionOffset::Reference,
        max_root_distance: Some(1e-6),
        ..EnvConfig::default()
    };
    let mut env = Env::new(humanoid.clone(), cartwheel, config, env_rng(0, 0)).unwrap();
    env.reset();
    let outcome = env.step(&[0.0f32; sim::ACTION_DIM]).unwrap();
    assert_eq!(outcome.done, Done::Failure);
    assert_eq!(env.last_failure(), Some(sim::Failure::Strayed));
    assert_eq!(env.last_failure().unwrap().describe(&humanoid), "strayed");
}
