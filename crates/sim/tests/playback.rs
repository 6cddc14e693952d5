//! Kinematic playback of DeepMimic's clips through the MuJoCo model: the converted poses put
//! the feet on the floor where the clip has them in stance.

mod common;

use sim::{Clip, Humanoid, Pose};

/// For each frame, the height of the lower foot (the stance foot) in metres.
fn stance_heights(humanoid: &Humanoid, clip: &Clip) -> Vec<f64> {
    let mut data = humanoid.new_data();
    clip.frames()
        .iter()
        .map(|pose: &Pose| {
            pose.write_qpos(humanoid, data.qpos_mut());
            data.kinematics();
            let [right, left] = humanoid.foot_heights(&data);
            right.min(left)
        })
        .collect()
}

#[test]
fn every_clip_keeps_its_stance_foot_on_the_floor() {
    let humanoid = Humanoid::new().unwrap();
    // DeepMimic's run sinks its feet up to ~7 cm at touchdown (DESIGN §4).
    for (name, sink, float) in [
        ("walk", 0.03, 0.03),
        ("jog", 0.04, 0.03),
        ("run", 0.08, 0.03),
    ] {
        let Some(path) = common::clip_path(name) else {
            return;
        };
        let clip = Clip::from_path(path).unwrap();
        let heights = stance_heights(&humanoid, &clip);
        let lowest = heights.iter().cloned().fold(f64::INFINITY, f64::min);
        let highest = heights.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        eprintln!("{name}: stance foot between {lowest:.3} and {highest:.3} m");
        assert!(lowest > -sink, "{name}: a foot sinks to {lowest:.3} m");
        // Running has flight phases: there the lower foot may leave the floor.
        let in_stance = heights.iter().filter(|h| h.abs() < float).count();
        assert!(
            in_stance * 2 >= heights.len(),
            "{name}: only {in_stance} of {} frames have a foot within {float} m of the floor",
            heights.len()
        );
        if name == "walk" {
            assert!(
                highest < float,
                "walk never leaves the ground, but a frame has {highest:.3} m"
            );
        }
    }
}

#[test]
fn a_wrong_axis_remap_would_put_the_feet_elsewhere() {
    // The same check on a clip whose root is turned on its side must fail: the test above can.
    let Some(path) = common::clip_path("walk") else {
        return;
    };
    let humanoid = Humanoid::new().unwrap();
    let clip = Clip::from_path(path).unwrap();
    let tilted: Vec<Pose> = clip
        .frames()
        .iter()
        .map(|p| Pose {
            root_rot: sim::math::Quat::from_axis_angle(
                [1.0, 0.0, 0.0],
                std::f64::consts::FRAC_PI_2,
            ) * p.root_rot,
            ..*p
        })
        .collect();
    let tilted = Clip::from_frames("tilted", clip.loop_mode(), tilted, 1.0 / 30.0).unwrap();
    let heights = stance_heights(&humanoid, &tilted);
    assert!(heights.iter().all(|h| h.abs() > 0.05), "{heights:?}");
}
