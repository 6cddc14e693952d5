//! Motion clips: DeepMimic's walk, jog and run load with the facts their provenance states,
//! convert to hinge angles and back, sample continuously, and bad files are refused.

mod common;

use sim::clip::column_name;
use sim::math::Quat;
use sim::{Clip, Humanoid, JointRotation, LoopMode, Pose};

fn load(name: &str) -> Option<Clip> {
    common::clip_path(name).map(|p| Clip::from_path(p).unwrap())
}

#[test]
fn deepmimic_clips_have_their_documented_length_rate_and_speed() {
    // (name, frames, duration s, speed m/s) from PROVENANCE.md.
    for (name, frames, duration, speed) in [
        ("walk", 39, 1.267, 0.98),
        ("jog", 26, 0.833, 2.80),
        ("run", 25, 0.800, 3.56),
    ] {
        let Some(clip) = load(name) else { return };
        assert_eq!(clip.frames().len(), frames, "{name}");
        assert!(
            (clip.duration() - duration).abs() < 1e-3,
            "{name}: {}",
            clip.duration()
        );
        assert!((clip.fps() - 30.0).abs() < 0.01, "{name}: {}", clip.fps());
        assert!(
            (clip.speed() - speed).abs() < 0.01,
            "{name}: {}",
            clip.speed()
        );
        assert_eq!(clip.loop_mode(), LoopMode::Wrap);
        // Z-up: the root stands at about the standing height, not along −y.
        let root = clip.frames()[0].root_pos;
        assert!(
            root[2] > 0.7 && root[2] < 0.95,
            "{name}: root height {}",
            root[2]
        );
        // Moving forward along +x.
        assert!(clip.cycle_offset()[0] > 0.9 * speed * duration);
    }
}

#[test]
fn hinge_angles_round_trip_to_the_clip_quaternions() {
    let humanoid = Humanoid::new().unwrap();
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        for (i, pose) in clip.frames().iter().enumerate() {
            let back = Pose::from_qpos(&humanoid, &pose.to_qpos(&humanoid));
            for (joint, (a, b)) in pose.joints.iter().zip(&back.joints).enumerate() {
                let error = a.quat().angle_to(b.quat());
                assert!(error < 1e-6, "{name} frame {i} joint {joint}: {error} rad");
            }
            assert!(pose.root_rot.angle_to(back.root_rot) < 1e-9);
        }
    }
}

#[test]
fn sampling_hits_frames_and_interpolates_between_them() {
    let Some(clip) = load("walk") else { return };
    let times = clip.frame_times();
    assert_eq!(clip.pose_at(times[5]), clip.frames()[5]);
    let mid = clip.pose_at(0.5 * (times[5] + times[6]));
    let (a, b) = (clip.frames()[5], clip.frames()[6]);
    for k in 0..3 {
        assert!((mid.root_pos[k] - 0.5 * (a.root_pos[k] + b.root_pos[k])).abs() < 1e-12);
    }
    let JointRotation::Spherical(qa) = a.joints[0] else {
        panic!("chest is spherical")
    };
    let JointRotation::Spherical(qm) = mid.joints[0] else {
        panic!("chest is spherical")
    };
    let JointRotation::Spherical(qb) = b.joints[0] else {
        panic!("chest is spherical")
    };
    let half = qa.angle_to(qb) / 2.0;
    assert!((qa.angle_to(qm) - half).abs() < 1e-9);
}

#[test]
fn the_root_tilt_counts_leaning_not_turning() {
    // A standing clip turned half round about the vertical and then leant 100° forwards.
    let standing = common::standing_clip(1.0, false);
    let upright = standing.frames()[0];
    let turned = Pose {
        root_rot: Quat::from_axis_angle([0.0, 0.0, 1.0], 170f64.to_radians()),
        ..upright
    };
    let leant = Pose {
        root_rot: Quat::from_axis_angle([0.0, 1.0, 0.0], 100f64.to_radians()) * turned.root_rot,
        ..upright
    };
    let clip = |frames| Clip::from_frames("tilt", LoopMode::None, frames, 1.0).unwrap();
    assert!(clip(vec![upright, turned]).largest_root_tilt() < 1e-9);
    let tilt = clip(vec![upright, leant, turned]).largest_root_tilt();
    assert!(
        (tilt.to_degrees() - 100.0).abs() < 1e-9,
        "{}",
        tilt.to_degrees()
    );
    // DeepMimic's locomotion leans its pelvis by no more than a third of a right angle.
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        let tilt = clip.largest_root_tilt().to_degrees();
        assert!(tilt > 1.0 && tilt < 35.0, "{name}: {tilt}°");
    }
}

#[test]
fn the_root_turn_counts_a_full_circle_that_comes_back_round() {
    // Twelve steps of 30° about the vertical end where they began: a full turn, not none.
    let standing = common::standing_clip(1.0, false);
    let upright = standing.frames()[0];
    let about_z = |degrees: f64| Pose {
        root_rot: Quat::from_axis_angle([0.0, 0.0, 1.0], degrees.to_radians()),
        ..upright
    };
    let clip = |frames| Clip::from_frames("turn", LoopMode::None, frames, 1.0).unwrap();
    let round: Vec<Pose> = (0..=12).map(|k| about_z(30.0 * k as f64)).collect();
    let turn = clip(round).largest_root_turn().to_degrees();
    assert!((turn - 360.0).abs() < 1e-9, "{turn}");
    // Turning 60° and back counts the 60° reached, not the 120° swept.
    let there_and_back = vec![about_z(0.0), about_z(30.0), about_z(60.0), about_z(0.0)];
    let turn = clip(there_and_back).largest_root_turn().to_degrees();
    assert!((turn - 60.0).abs() < 1e-9, "{turn}");
    // DeepMimic's locomotion sways its pelvis through less than a twelfth of a turn.
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        let turn = clip.largest_root_turn().to_degrees();
        assert!(turn > 1.0 && turn < 30.0, "{name}: {turn}°");
    }
}

/// The largest change of any rotation between two poses, radians, and of the root position.
fn pose_gap(a: &Pose, b: &Pose) -> (f64, f64) {
    let rot = a
        .joints
        .iter()
        .zip(&b.joints)
        .map(|(x, y)| x.quat().angle_to(y.quat()))
        .chain([a.root_rot.angle_to(b.root_rot)])
        .fold(0.0, f64::max);
    let pos = (0..3)
        .map(|k| (a.root_pos[k] - b.root_pos[k]).abs())
        .fold(0.0, f64::max);
    (rot, pos)
}

#[test]
fn looping_carries_the_root_on_and_is_continuous_but_for_the_clip_cut() {
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        let d = clip.duration();
        let offset = clip.cycle_offset();
        // One cycle later: the same pose, the root moved on by the cycle offset.
        for t in [0.1, 0.37, 0.61] {
            let (now, later) = (clip.pose_at(t), clip.pose_at(t + 2.0 * d));
            assert!((later.root_pos[0] - now.root_pos[0] - 2.0 * offset[0]).abs() < 1e-9);
            assert!((later.root_pos[2] - now.root_pos[2]).abs() < 1e-12);
            assert!(pose_gap(&now, &later).0 < 1e-9);
        }
        // Across the wrap, the jump is at most the cut between the last and first frames
        // (which DeepMimic's clips have), and the root position does not jump.
        let frames = clip.frames();
        let mut first_moved = frames[0];
        first_moved.root_pos[0] += offset[0];
        first_moved.root_pos[1] += offset[1];
        let cut = pose_gap(&frames[frames.len() - 1], &first_moved);
        let step = 1e-6;
        let jump = pose_gap(&clip.pose_at(d - step), &clip.pose_at(d + step));
        assert!(
            jump.0 <= cut.0 + 1e-4,
            "{name}: jump {} > cut {}",
            jump.0,
            cut.0
        );
        assert!(
            jump.1 < 1e-3,
            "{name}: root jumps {} m across the wrap",
            jump.1
        );
        // Elsewhere sampling is continuous.
        let inner = pose_gap(&clip.pose_at(0.4 * d - step), &clip.pose_at(0.4 * d + step));
        assert!(inner.0 < 1e-4 && inner.1 < 1e-4, "{name}: {inner:?}");
    }
}

#[test]
fn velocities_match_the_motion() {
    let humanoid = Humanoid::new().unwrap();
    for name in ["walk", "run"] {
        let Some(clip) = load(name) else { return };
        // Mean forward root velocity over a cycle is the clip's speed.
        let n = 200;
        let mean_vx: f64 = (0..n)
            .map(|i| {
                clip.qvel_at(
                    &humanoid,
                    clip.duration() * i as f64 / n as f64,
                    1.0 / 120.0,
                )[0]
            })
            .sum::<f64>()
            / n as f64;
        assert!(
            (mean_vx - clip.speed()).abs() < 0.05 * clip.speed(),
            "{name}: {mean_vx}"
        );
        // A hinge rate integrates to the hinge's change.
        let (t0, t1) = (0.2, 0.3);
        let (q0, q1) = (
            clip.pose_at(t0).to_qpos(&humanoid),
            clip.pose_at(t1).to_qpos(&humanoid),
        );
        let knee = humanoid.joint(sim::Joint::RightKnee).qpos.start;
        let steps = 2000;
        let integral: f64 = (0..steps)
            .map(|i| {
                let t = t0 + (i as f64 + 0.5) * (t1 - t0) / steps as f64;
                clip.qvel_at(&humanoid, t, 1e-4)[knee - 1] * (t1 - t0) / steps as f64
            })
            .sum();
        assert!(
            (integral - (q1[knee] - q0[knee])).abs() < 1e-3,
            "{name}: {integral} vs {}",
            q1[knee] - q0[knee]
        );
    }
}

fn frame_row(duration: f64) -> Vec<f64> {
    let mut row = vec![0.0; 44];
    row[0] = duration;
    row[2] = 0.85;
    // Identity quaternions for the root and the spherical joints, zero angles elsewhere.
    for w in [4, 8, 12, 16, 21, 25, 30, 35, 39] {
        row[w] = 1.0;
    }
    row
}

fn clip_text(rows: &[Vec<f64>]) -> String {
    serde_json_text(rows, "wrap")
}

fn serde_json_text(rows: &[Vec<f64>], mode: &str) -> String {
    let rows: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "[{}]",
                r.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            )
        })
        .collect();
    format!("{{\"Loop\": \"{mode}\", \"Frames\": [{}]}}", rows.join(","))
}

#[test]
fn any_frame_rate_and_length_loads() {
    let rows: Vec<Vec<f64>> = (0..7)
        .map(|i| frame_row(if i == 6 { 0.0 } else { 0.01 }))
        .collect();
    let clip = Clip::from_json_str(&clip_text(&rows), "fast.txt").unwrap();
    assert!((clip.fps() - 100.0).abs() < 1e-9);
    assert_eq!(
        clip.frames()[0].joints[0],
        JointRotation::Spherical(Quat::IDENTITY)
    );
    let one =
        Clip::from_json_str(&serde_json_text(&[frame_row(0.0)], "none"), "still.txt").unwrap();
    assert_eq!(one.duration(), 0.0);
    assert_eq!(one.pose_at(3.0), one.frames()[0]);
    // Optional keys are ignored.
    let extra = format!(
        "{{\"Loop\": \"none\", \"RightJoints\": [3, 4], \"Frames\": [{:?}, {:?}]}}",
        frame_row(0.5),
        frame_row(0.0)
    );
    assert_eq!(Clip::from_json_str(&extra, "x").unwrap().duration(), 0.5);
}

#[test]
fn quaternions_off_unit_length_are_normalised_and_counted() {
    let mut rows = vec![frame_row(0.1), frame_row(0.1), frame_row(0.0)];
    let exact = Clip::from_json_str(&clip_text(&rows), "exact.txt").unwrap();
    assert_eq!(exact.quaternion_repair().normalized, 0);
    assert_eq!(exact.quaternion_repair().total, 27);
    // DeepMimic's clips hold norms from 0.85 to 1.06: scaled, the rotation is the same.
    for x in &mut rows[2][16..20] {
        *x *= 0.88; // the right hip, in the last frame
    }
    rows[0][8] *= 1.05; // the chest's w alone, in the first frame
    let loose = Clip::from_json_str(&clip_text(&rows), "loose.txt").unwrap();
    let repair = loose.quaternion_repair();
    assert_eq!((repair.normalized, repair.total), (2, 27));
    assert!((repair.largest_deviation - 0.12).abs() < 1e-9, "{repair:?}");
    assert_eq!(loose.frames()[2], exact.frames()[2]);
    let chest = |clip: &Clip| match clip.frames()[0].joints[0] {
        JointRotation::Spherical(q) => q,
        JointRotation::Revolute(_) => unreachable!("the chest is spherical"),
    };
    assert!((chest(&loose).norm() - 1.0).abs() < 1e-12);
}

#[test]
fn bad_files_are_refused_naming_the_file_frame_and_column() {
    let good = || vec![frame_row(0.1), frame_row(0.1), frame_row(0.0)];
    let mut short = good();
    short[1].pop();
    let mut negative = good();
    negative[0][0] = -0.1;
    let mut not_unit = good();
    not_unit[2][16] = 0.3; // right hip w
    let mut zero_quaternion = good();
    zero_quaternion[1][4..8].fill(0.0); // the root rotation
    let mut too_long = good();
    too_long[0][8] = 1.6; // chest w
    let mut text_cases: Vec<(String, &str)> = vec![
        ("not json at all".into(), "bad.txt: not a JSON clip"),
        ("[1, 2]".into(), "bad.txt: expected a JSON object"),
        (
            "{\"Loop\": \"wrap\"}".into(),
            "bad.txt: no \"Frames\" array",
        ),
        (
            "{\"Loop\": \"wrap\", \"Frames\": []}".into(),
            "bad.txt: \"Frames\" holds no frames",
        ),
        (
            "{\"Loop\": \"bounce\", \"Frames\": []}".into(),
            "\"Loop\" is \"bounce\"",
        ),
        (
            clip_text(&short),
            "bad.txt: frames[1]: has 43 numbers, expected 44",
        ),
        (
            clip_text(&negative),
            "bad.txt: frames[0][0] (duration): duration -0.1 must be positive",
        ),
        (
            clip_text(&not_unit),
            "bad.txt: frames[2][16] (right_hip rotation w): quaternion has norm 0.3000, too far \
             from 1 to be a rotation",
        ),
        (
            clip_text(&zero_quaternion),
            "bad.txt: frames[1][4] (root rotation w): quaternion has norm 0.0000",
        ),
        (
            clip_text(&too_long),
            "bad.txt: frames[0][8] (chest rotation w): quaternion has norm 1.6000",
        ),
    ];
    let mut nan = clip_text(&good());
    nan = nan.replacen("0.85", "\"nan\"", 1);
    text_cases.push((
        nan,
        "bad.txt: frames[0][2] (root position y): \"nan\" is not a finite number",
    ));
    let mut zero_inside = good();
    zero_inside[1][0] = 0.0;
    text_cases.push((
        clip_text(&zero_inside),
        "frames[1][0] (duration): duration 0 must be positive",
    ));
    for (text, message) in text_cases {
        let err = Clip::from_json_str(&text, "bad.txt")
            .unwrap_err()
            .to_string();
        assert!(err.contains(message), "expected `{message}` in `{err}`");
    }
    let err = Clip::from_path("/nonexistent/clip.txt")
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("/nonexistent/clip.txt: cannot read"),
        "{err}"
    );
    assert_eq!(column_name(5), "root rotation x");
}

/// A hip flexing steadily from 70° to 120° (a tuck), with a little abduction and twist.
fn tuck_clip() -> Clip {
    let standing = common::standing_clip(1.0, false).frames()[0];
    let frames = (0..=10)
        .map(|i| {
            let flexion = -1.2 - 0.08 * i as f64;
            let mut pose = standing;
            pose.joints[sim::Joint::RightHip as usize] =
                JointRotation::Spherical(Quat::from_euler_xyz([0.1, flexion, 0.05]));
            pose
        })
        .collect();
    Clip::from_frames("tuck", LoopMode::None, frames, 0.1).unwrap()
}

#[test]
fn a_hip_flexed_past_ninety_degrees_keeps_its_hinges_in_range_and_its_rates_smooth() {
    let humanoid = Humanoid::new().unwrap();
    let clip = tuck_clip();
    let hip = humanoid.joint(sim::Joint::RightHip);
    for i in 0..=100 {
        let t = i as f64 / 100.0;
        let mut qpos = vec![0.0; humanoid.nq()];
        clip.write_qpos_at(&humanoid, t, &mut qpos);
        let hinges = &qpos[hip.qpos.clone()];
        // Past 90° the principal Euler triple has x and z near ±π, outside ±1.2 and ±1.
        assert_eq!(
            sim::clip::range_excess(&humanoid, hip, hinges),
            0.0,
            "t {t}: {hinges:?}"
        );
        let expected = [0.1, -1.2 - 0.8 * t, 0.05];
        for (h, e) in hinges.iter().zip(expected) {
            assert!((h - e).abs() < 1e-6, "t {t}: {hinges:?}");
        }
        // Rates: flexion at −0.8 rad/s, the other two still, through the 90° crossing.
        let qvel = clip.qvel_at(&humanoid, t.clamp(0.01, 0.99), 0.01);
        let rates = &qvel[hip.qvel.clone()];
        assert!((rates[1] + 0.8).abs() < 1e-3, "t {t}: {rates:?}");
        assert!(
            rates[0].abs() < 1e-3 && rates[2].abs() < 1e-3,
            "t {t}: {rates:?}"
        );
    }
}

#[test]
fn walk_jog_and_run_keep_the_principal_euler_angles_everywhere() {
    // Their hips never flex past 90°, so following each joint's rotation continuously leaves
    // their qpos (and every walk, jog and run figure) as the principal triple had it.
    let humanoid = Humanoid::new().unwrap();
    let mut qpos = vec![0.0; humanoid.nq()];
    for name in ["walk", "jog", "run"] {
        let Some(clip) = load(name) else { return };
        // Four samples per frame interval, over a cycle.
        let samples = 4 * clip.frames().len();
        for k in 0..samples {
            let time = clip.duration() * k as f64 / samples as f64;
            clip.write_qpos_at(&humanoid, time, &mut qpos);
            let pose = clip.pose_at(time);
            for joint in humanoid.joints() {
                if let JointRotation::Spherical(q) = pose.joint(joint.joint) {
                    let principal = q.euler_xyz_branches()[0];
                    assert_eq!(
                        &qpos[joint.qpos.clone()],
                        &principal[..],
                        "{name} at {time} s"
                    );
                }
            }
        }
    }
}

#[test]
fn a_joint_beyond_its_ranges_on_both_triples_keeps_continuous_angles() {
    // A hip turning steadily from rest to (−2.0, 0.5, −2.2): its principal triple leaves the
    // ranges (x ±1.2, z ±1) by 2.0 rad at the end, the other one, (1.14, 2.64, 0.94), by 1.07
    // (y past 1.57). Choosing whichever is out of range by less would jump x and z by π
    // halfway; the track stays on the principal triple, whose angles move smoothly.
    let humanoid = Humanoid::new().unwrap();
    let standing = common::standing_clip(1.0, false).frames()[0];
    let frames = (0..=20)
        .map(|i| {
            let s = i as f64 / 20.0;
            let mut pose = standing;
            pose.joints[sim::Joint::RightHip as usize] =
                JointRotation::Spherical(Quat::from_euler_xyz([-2.0 * s, 0.5, -2.2 * s]));
            pose
        })
        .collect();
    let clip = Clip::from_frames("spread", LoopMode::None, frames, 0.05).unwrap();
    let hip = humanoid.joint(sim::Joint::RightHip);
    let mut qpos = vec![0.0; humanoid.nq()];
    let mut previous: Option<Vec<f64>> = None;
    for i in 0..=200 {
        let t = i as f64 / 200.0;
        clip.write_qpos_at(&humanoid, t, &mut qpos);
        let hinges = qpos[hip.qpos.clone()].to_vec();
        if i % 10 == 0 {
            // On a frame: the frame's principal angles.
            let expected = [-2.0 * t, 0.5, -2.2 * t];
            for (h, e) in hinges.iter().zip(expected) {
                assert!((h - e).abs() < 1e-6, "t {t}: {hinges:?}");
            }
        }
        if let Some(previous) = previous {
            let step = hinges
                .iter()
                .zip(&previous)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(step < 0.02, "t {t}: a step of {step} rad");
        }
        previous = Some(hinges);
    }
    // A clip that starts in a tuck (hip flexed 120°) starts on the triple within the ranges:
    // the other one.
    let mut tucked = standing;
    tucked.joints[sim::Joint::RightHip as usize] =
        JointRotation::Spherical(Quat::from_euler_xyz([0.1, -2.1, 0.05]));
    let alone = Clip::from_frames("tucked", LoopMode::None, vec![tucked], 0.05).unwrap();
    alone.write_qpos_at(&humanoid, 0.0, &mut qpos);
    for (h, e) in qpos[hip.qpos.clone()].iter().zip([0.1, -2.1, 0.05]) {
        assert!((h - e).abs() < 1e-9, "{:?}", &qpos[hip.qpos.clone()]);
    }
}
