//! Physics at the 1/120 s step: PD standing, a passive fall, contacts, stability.

use sim::Humanoid;
use sim::mujoco_rs::prelude::*;

const STEPS_PER_SECOND: usize = 120;

fn humanoid() -> Humanoid {
    Humanoid::new().expect("the embedded model loads")
}

fn assert_finite<M: sim::mujoco_rs::wrappers::mj_model::traits::ModelType>(
    data: &MjData<M>,
    when: &str,
) {
    assert!(
        data.qpos().iter().all(|x| x.is_finite()),
        "non-finite qpos {when}"
    );
    assert!(
        data.qvel().iter().all(|x| x.is_finite()),
        "non-finite qvel {when}"
    );
}

#[test]
fn pd_holds_the_zero_pose_upright_for_two_seconds() {
    let h = humanoid();
    let mut data = h.new_data();
    // qpos0 is the zero pose standing on the floor; PD targets 0 hold it.
    data.forward();
    let start_z = data.qpos()[2];
    for step in 0..2 * STEPS_PER_SECOND {
        data.ctrl_mut().fill(0.0);
        data.step();
        assert_finite(&data, &format!("at step {step}"));
        let z = data.qpos()[2];
        assert!(z > 0.7, "root height {z} at step {step}");
        assert!(!h.non_foot_ground_contact(&data), "fell at step {step}");
    }
    // Standing still, not merely above 0.7 m: within a centimetre, feet on the floor, joints
    // near their targets, upright.
    let z = data.qpos()[2];
    assert!(
        (z - start_z).abs() < 0.01,
        "root moved from {start_z} to {z}"
    );
    let feet = h.foot_bodies();
    let touching = h.ground_contact_bodies(&data);
    assert!(
        feet.iter().all(|f| touching.contains(f)),
        "feet not both on the floor: {touching:?}"
    );
    let worst = data.qpos()[7..].iter().fold(0.0f64, |m, q| m.max(q.abs()));
    assert!(worst < 0.05, "a joint drifted {worst} rad from its target");
    let w = data.qpos()[3];
    assert!(w.abs() > 0.999, "root rotated: quaternion w = {w}");
}

#[test]
fn passive_humanoid_falls_within_three_seconds() {
    let mut h = humanoid();
    // Passive: actuation switched off in the model options (only joint damping, limits,
    // gravity and contacts remain).
    h.model_mut().opt_mut().disableflags |= MjtDisableBit::mjDSBL_ACTUATION as i32;
    let mut data = h.new_data();
    let mut fell_at = None;
    for step in 0..3 * STEPS_PER_SECOND {
        data.ctrl_mut().fill(0.0);
        data.step();
        assert_finite(&data, &format!("at step {step}"));
        if h.non_foot_ground_contact(&data) {
            fell_at = Some(step);
            break;
        }
    }
    let step = fell_at.expect("a non-foot body touches the ground within 3 s");
    // It really fell: the root is far below standing height, and it took a while.
    assert!(
        data.qpos()[2] < 0.5,
        "root height {} at contact",
        data.qpos()[2]
    );
    assert!(
        step > STEPS_PER_SECOND / 4,
        "contact already at step {step}"
    );
    let bodies = h.ground_contact_bodies(&data);
    assert!(bodies.iter().any(|b| !h.foot_bodies().contains(b)));
}

#[test]
fn actuators_matter_the_pd_humanoid_does_not_fall_where_the_passive_one_does() {
    // The same three seconds with PD on: it stays up (the passive test is about actuation,
    // not about the initial state).
    let h = humanoid();
    let mut data = h.new_data();
    for step in 0..3 * STEPS_PER_SECOND {
        data.ctrl_mut().fill(0.0);
        data.step();
        assert!(!h.non_foot_ground_contact(&data), "fell at step {step}");
    }
}

#[test]
fn only_the_floor_makes_contacts() {
    // Drive the joints to random targets (within their ranges) for a few seconds: the
    // character tumbles, and every contact must be body-versus-floor (no self-collision).
    let h = humanoid();
    let mut data = h.new_data();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let floor = h.floor_geom() as i32;
    let mut contacts_seen = 0;
    let mut max_speed = 0.0f64;
    for step in 0..4 * STEPS_PER_SECOND {
        if step % 15 == 0 {
            // New PD targets at 8 Hz, anywhere in each hinge's range.
            let targets: Vec<f64> = h
                .actuators()
                .iter()
                .map(|a| a.range[0] + (a.range[1] - a.range[0]) * uniform())
                .collect();
            data.ctrl_mut().copy_from_slice(&targets);
        }
        data.step();
        assert_finite(&data, &format!("at step {step}"));
        for c in data.contact() {
            assert!(
                c.geom[0] == floor || c.geom[1] == floor,
                "self-contact {:?}",
                c.geom
            );
            contacts_seen += 1;
        }
        max_speed = data.qvel().iter().fold(max_speed, |m, v| m.max(v.abs()));
    }
    assert!(contacts_seen > 0);
    // Violent but bounded: no blow-up at the 1/120 s step.
    assert!(max_speed < 100.0, "max |qvel| {max_speed}");
}

#[test]
fn ground_contact_detection_names_the_touching_body() {
    // Lay the zero pose flat on its back with the body axis 0.1 m above the floor: the chest
    // and head spheres (radii 0.11 and 0.1025) touch, and that counts as a non-foot contact.
    let h = humanoid();
    let mut data = h.new_data();
    h.set_zero_pose(&mut data, 0.0, 0.0, 0.1);
    // Rotate -90° about y: the body axis (up) points along -x, the face (+x) up.
    let half = -std::f64::consts::FRAC_PI_4;
    data.qpos_mut()[3..7].copy_from_slice(&[half.cos(), 0.0, half.sin(), 0.0]);
    data.forward();
    let touching: Vec<&str> = h
        .ground_contact_bodies(&data)
        .iter()
        .map(|&b| h.body_name(b).unwrap())
        .collect();
    assert!(
        touching.contains(&"chest") && touching.contains(&"neck"),
        "{touching:?}"
    );
    assert!(h.non_foot_ground_contact(&data));
    // Standing on the feet only is not a fall.
    let mut data = h.new_data();
    let standing = h.standing_root_height();
    h.set_zero_pose(&mut data, 0.0, 0.0, standing - 0.001);
    data.forward();
    let touching = h.ground_contact_bodies(&data);
    assert_eq!(touching.len(), 2, "{touching:?}");
    assert!(!h.non_foot_ground_contact(&data));
}

/// Drives one hinge's PD target to `target` for half a second (every other target 0) and
/// returns the angle it reached.
fn angle_reached(h: &Humanoid, hinge: &str, target: f64) -> f64 {
    let act = h
        .actuators()
        .iter()
        .position(|a| a.name == hinge)
        .expect("a humanoid3d hinge");
    let mut data = h.new_data();
    data.forward();
    for _ in 0..STEPS_PER_SECOND / 2 {
        data.ctrl_mut().fill(0.0);
        data.ctrl_mut()[act] = target;
        data.step();
    }
    assert_finite(&data, &format!("driving {hinge} to {target}"));
    data.qpos()[h.actuators()[act].qpos]
}

#[test]
fn deepmimic_joint_limits_free_the_spherical_hinges_and_keep_the_knees_and_elbows() {
    let hinges = humanoid();
    let deepmimic = hinges.with_joint_limits(sim::JointLimits::DeepMimic);
    for (a, b) in hinges.actuators().iter().zip(deepmimic.actuators()) {
        // The declared ranges stay (they choose the clips' Euler angles); only what MuJoCo
        // enforces changes, and only for the spherical joints' hinges.
        assert_eq!(a.range, b.range, "{}", a.name);
        assert!(a.limited, "{} is limited in the embedded model", a.name);
        assert_eq!(b.limited, a.joint.dof() == 1, "{}", b.name);
    }
    // right_shoulder_x's range is [-3.14, 0.5]: held there by one model, not by the other.
    let held = angle_reached(&hinges, "right_shoulder_x", 1.2);
    let free = angle_reached(&deepmimic, "right_shoulder_x", 1.2);
    assert!(held < 0.55, "a limited shoulder reached {held} rad");
    assert!(free > 0.9, "a free shoulder reached only {free} rad");
    // The knees keep their limit, [-3.14, 0], in both (MuJoCo's limit is soft: a target 0.6
    // rad past it presses the knee 0.08 rad in).
    let knee = angle_reached(&hinges, "right_knee", 0.6);
    assert!(knee < 0.15, "a knee bent {knee} rad the wrong way");
    assert_eq!(angle_reached(&deepmimic, "right_knee", 0.6), knee);
    // And back: the embedded model's limits again.
    let again = deepmimic.with_joint_limits(sim::JointLimits::Hinges);
    assert_eq!(again.actuators(), hinges.actuators());
    assert!(angle_reached(&again, "right_shoulder_x", 1.2) < 0.55);
}
