//! The model's dimensions, masses, geometry, layout and joint conventions.

use std::path::PathBuf;

use sim::mujoco_rs::prelude::*;
use sim::{Humanoid, Joint, JointKind};

fn humanoid() -> Humanoid {
    Humanoid::new().expect("the embedded model loads")
}

#[test]
fn dimensions_and_timestep() {
    let h = humanoid();
    assert_eq!((h.nq(), h.nv(), h.nu()), (35, 34, 28));
    assert!(
        (h.timestep() - 1.0 / 120.0).abs() < 1e-15,
        "timestep {}",
        h.timestep()
    );
    assert!((sim::TIMESTEP - 1.0 / 120.0).abs() < 1e-15);
}

#[test]
fn total_mass_is_45_kg() {
    let h = humanoid();
    let total: f64 = h.model().body_mass().iter().sum();
    assert!((total - 45.0).abs() < 0.1, "total mass {total}");
    assert!((h.total_mass() - total).abs() < 1e-12);
}

#[test]
fn body_masses_are_deepmimics() {
    let h = humanoid();
    let expected = [
        ("root", 6.0),
        ("chest", 14.0),
        ("neck", 2.0),
        ("right_hip", 4.5),
        ("right_knee", 3.0),
        ("right_ankle", 1.0),
        ("right_shoulder", 1.5),
        ("right_elbow", 1.0),
        ("right_wrist", 0.5),
        ("left_hip", 4.5),
        ("left_knee", 3.0),
        ("left_ankle", 1.0),
        ("left_shoulder", 1.5),
        ("left_elbow", 1.0),
        ("left_wrist", 0.5),
    ];
    for (name, mass) in expected {
        let id = h.body_id(name).unwrap_or_else(|| panic!("no body {name}"));
        let got = h.model().body_mass()[id];
        assert!(
            (got - mass).abs() < 1e-9,
            "{name}: {got} kg, expected {mass}"
        );
    }
    // World body + 15 character bodies, nothing else carries mass.
    assert_eq!(h.model().nbody(), 16);
}

#[test]
fn standing_root_height_matches_deepmimic() {
    let h = humanoid();
    // Place the zero pose high, find the lowest point, and drop the root by that much.
    let mut data = h.new_data();
    h.set_zero_pose(&mut data, 0.0, 0.0, 2.0);
    data.kinematics();
    let standing = 2.0 - h.lowest_point(&data);
    assert!(
        (standing - sim::DEEPMIMIC_STANDING_ROOT_HEIGHT).abs() < 0.02,
        "standing root height {standing}, DeepMimic 0.8819"
    );
    assert!((h.standing_root_height() - standing).abs() < 1e-9);
    // The lowest points are the soles of the feet: sole 0.05 m below the ankle joints.
    let [right, left] = h.foot_bodies();
    for foot in [right, left] {
        let ankle_z = data.xpos()[foot][2];
        assert!((ankle_z - 0.05 - h.lowest_point(&data)).abs() < 1e-9);
    }
    // The model's default pose (qpos0) is that standing pose, just clear of the floor.
    let root_z0 = h.model().qpos0()[2];
    assert!(
        root_z0 > standing && root_z0 - standing < 1e-3,
        "qpos0 root z {root_z0}"
    );
}

#[test]
fn index_tables_follow_qpos_order() {
    let h = humanoid();
    let model = h.model();
    // Actuator i drives qpos[7 + i] / qvel[6 + i], and its name is the hinge name.
    for (i, act) in h.actuators().iter().enumerate() {
        assert_eq!(act.qpos, 7 + i, "{}", act.name);
        assert_eq!(act.qvel, 6 + i, "{}", act.name);
        assert_eq!(model.actuator_trnid()[i][0] as usize, act.hinge);
        assert_eq!(
            model.id_to_name(MjtObjBase::mjOBJ_JOINT, act.hinge),
            Some(act.name.as_str())
        );
    }
    // The joint table covers every hinge exactly once.
    let mut covered = vec![0; h.nq()];
    for entry in h.joints() {
        assert_eq!(entry.qpos.len(), entry.joint.dof());
        assert_eq!(entry.qvel, entry.qpos.start - 1..entry.qpos.end - 1);
        assert_eq!(entry.actuators, entry.qpos.start - 7..entry.qpos.end - 7);
        assert_eq!(h.body_name(entry.body), Some(entry.joint.name()));
        assert_eq!(model.body_dofnum()[entry.body] as usize, entry.joint.dof());
        for q in entry.qpos.clone() {
            covered[q] += 1;
        }
        for (axis, act) in entry.actuators.clone().enumerate() {
            assert_eq!(h.actuators()[act].joint, entry.joint);
            assert_eq!(h.actuators()[act].axis, axis);
        }
    }
    assert!(covered[..7].iter().all(|&c| c == 0));
    assert!(covered[7..].iter().all(|&c| c == 1));
    // The documented layout (lib.rs, humanoid3d.xml).
    let starts: Vec<(Joint, usize)> = h.joints().iter().map(|j| (j.joint, j.qpos.start)).collect();
    let expected = [
        (Joint::Chest, 7),
        (Joint::Neck, 10),
        (Joint::RightHip, 21),
        (Joint::RightKnee, 24),
        (Joint::RightAnkle, 25),
        (Joint::RightShoulder, 13),
        (Joint::RightElbow, 16),
        (Joint::LeftHip, 28),
        (Joint::LeftKnee, 31),
        (Joint::LeftAnkle, 32),
        (Joint::LeftShoulder, 17),
        (Joint::LeftElbow, 20),
    ];
    assert_eq!(starts, expected);
    assert_eq!(h.joint(Joint::LeftKnee).qpos, 31..32);
}

#[test]
fn gains_and_limits_are_deepmimics() {
    let h = humanoid();
    for act in h.actuators() {
        let (kp, kd, torque) = act.joint.deepmimic_pd();
        assert_eq!(
            (act.kp, act.kd, act.torque_limit),
            (kp, kd, torque),
            "{}",
            act.name
        );
        let model = h.model();
        let armature = model.dof_armature()[act.qvel];
        assert!(
            (0.01..=0.02).contains(&armature),
            "{}: armature {armature}",
            act.name
        );
        assert_eq!(
            model.jnt_stiffness()[act.hinge],
            0.0,
            "{}: no passive spring",
            act.name
        );
    }
    assert_eq!(h.kp().len(), 28);
    assert_eq!(h.torque_limits()[17], 150.0); // right_knee
}

#[test]
fn named_bodies_and_geoms() {
    let h = humanoid();
    let name = |b| h.body_name(b).unwrap().to_string();
    assert_eq!(h.foot_bodies().map(name), ["right_ankle", "left_ankle"]);
    assert_eq!(
        h.end_effector_bodies().map(name),
        ["right_ankle", "left_ankle", "right_wrist", "left_wrist"]
    );
    assert_eq!(name(h.root_body()), "root");
    let floor = h.floor_geom();
    assert_eq!(h.model().geom_type()[floor], MjtGeomBase::mjGEOM_PLANE);
    assert_eq!(h.model().geom_bodyid()[floor], 0);
    // The wrists are welded to the forearms.
    for wrist in ["right_wrist", "left_wrist"] {
        assert_eq!(h.model().body_jntnum()[h.body_id(wrist).unwrap()], 0);
    }
}

type Quat = [f64; 4];

fn qmul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn axis_angle(axis: [f64; 3], angle: f64) -> Quat {
    let (s, c) = (angle / 2.0).sin_cos();
    [c, axis[0] * s, axis[1] * s, axis[2] * s]
}

fn conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

fn same_rotation(a: Quat, b: Quat) -> bool {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    (dot.abs() - 1.0).abs() < 1e-9
}

#[test]
fn spherical_joints_are_intrinsic_xyz_euler() {
    let h = humanoid();
    let mut data = h.new_data();
    let (a, b, c) = (0.3, -0.5, 0.2);
    for entry in h.joints() {
        h.set_zero_pose(&mut data, 0.0, 0.0, 1.5);
        // A tilted, turned root, so that the test does not depend on the root frame.
        data.qpos_mut()[3..7].copy_from_slice(&qmul(
            axis_angle([0.0, 0.0, 1.0], 0.7),
            axis_angle([1.0, 0.0, 0.0], 0.2),
        ));
        let angles: &[f64] = match entry.joint.kind() {
            JointKind::Spherical => &[a, b, c],
            JointKind::Revolute => &[a],
        };
        data.qpos_mut()[entry.qpos.clone()].copy_from_slice(angles);
        data.kinematics();
        let parent = h.model().body_parentid()[entry.body] as usize;
        let local = qmul(conj(data.xquat()[parent]), data.xquat()[entry.body]);
        let expected = match entry.joint.kind() {
            JointKind::Spherical => qmul(
                qmul(
                    axis_angle([1.0, 0.0, 0.0], a),
                    axis_angle([0.0, 1.0, 0.0], b),
                ),
                axis_angle([0.0, 0.0, 1.0], c),
            ),
            JointKind::Revolute => axis_angle([0.0, -1.0, 0.0], a),
        };
        assert!(
            same_rotation(local, expected),
            "{}: {local:?} vs {expected:?}",
            entry.joint
        );
    }
}

#[test]
fn knee_flexion_is_deepmimics_negative_angle() {
    // DeepMimic's knee range is [-3.14, 0]: a negative angle about its +Z (the right side)
    // swings the shin backwards. Here +Z is MuJoCo -y, and the angle is the same.
    let h = humanoid();
    let mut data = h.new_data();
    h.set_zero_pose(&mut data, 0.0, 0.0, 1.5);
    let theta = -1.0;
    data.qpos_mut()[h.joint(Joint::RightKnee).qpos.start] = theta;
    data.kinematics();
    let knee = data.xpos()[h.joint(Joint::RightKnee).body];
    let ankle = data.xpos()[h.joint(Joint::RightAnkle).body];
    let shin = 0.40987;
    // DeepMimic: the shin (0, -1, 0) rotated by theta about +Z is (sin θ, -cos θ, 0), which
    // maps to MuJoCo (sin θ, 0, -cos θ).
    let expected = [shin * f64::sin(theta), 0.0, -shin * f64::cos(theta)];
    for i in 0..3 {
        assert!((ankle[i] - knee[i] - expected[i]).abs() < 1e-9, "axis {i}");
    }
    assert!(ankle[0] < knee[0], "the foot moves back");
}

/// DeepMimic's data folder: `STRIDE_DEEPMIMIC_DATA`, else `../shared/data/deepmimic` beside
/// the workspace.
fn deepmimic_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("STRIDE_DEEPMIMIC_DATA") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/deepmimic"),
    };
    dir.join("characters/humanoid3d.txt")
        .is_file()
        .then_some(dir)
}

fn read_json(path: PathBuf) -> serde_json::Value {
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// DeepMimic (Y-up) position to MuJoCo (Z-up).
fn to_mujoco(x: f64, y: f64, z: f64) -> [f64; 3] {
    [x, -z, y]
}

#[test]
fn model_matches_deepmimic_character_file() {
    let Some(dir) = deepmimic_dir() else {
        eprintln!("skipped: DeepMimic's data not found (set STRIDE_DEEPMIMIC_DATA)");
        return;
    };
    let character = read_json(dir.join("characters/humanoid3d.txt"));
    let controller = read_json(dir.join("controllers/humanoid3d_ctrl.txt"));
    let h = humanoid();
    let model = h.model();
    let num = |v: &serde_json::Value, key: &str| -> f64 {
        v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing in {v}"))
    };
    let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-6, "{what}: {a} vs {b}");

    let joints = character["Skeleton"]["Joints"].as_array().unwrap();
    let names: Vec<&str> = joints.iter().map(|j| j["Name"].as_str().unwrap()).collect();
    let mut end_effectors = Vec::new();
    for j in joints {
        let name = j["Name"].as_str().unwrap();
        let body = h.body_id(name).unwrap_or_else(|| panic!("no body {name}"));
        let parent = j["Parent"].as_i64().unwrap();
        if parent >= 0 {
            let parent_name = names[parent as usize];
            assert_eq!(
                h.body_name(model.body_parentid()[body] as usize),
                Some(parent_name)
            );
            let pos = to_mujoco(num(j, "AttachX"), num(j, "AttachY"), num(j, "AttachZ"));
            for (i, &expected) in pos.iter().enumerate() {
                close(
                    model.body_pos()[body][i],
                    expected,
                    &format!("{name} pos[{i}]"),
                );
            }
        }
        if num(j, "IsEndEffector") == 1.0 {
            end_effectors.push(body);
        }
        let limit = |k: usize| {
            [
                num(j, &format!("LimLow{k}")),
                num(j, &format!("LimHigh{k}")),
            ]
        };
        let range = |hinge: &str| {
            model.jnt_range()[model.name_to_id(MjtObjBase::mjOBJ_JOINT, hinge).unwrap()]
        };
        match j["Type"].as_str().unwrap() {
            "spherical" => {
                let [x, y, z] = [
                    range(&format!("{name}_x")),
                    range(&format!("{name}_y")),
                    range(&format!("{name}_z")),
                ];
                let [l0, l1, l2] = [limit(0), limit(1), limit(2)];
                let what = format!("{name} limits");
                close(x[0], l0[0], &what);
                close(x[1], l0[1], &what);
                // MuJoCo z is DeepMimic y; MuJoCo y is DeepMimic -z.
                close(z[0], l1[0], &what);
                close(z[1], l1[1], &what);
                close(y[0], -l2[1], &what);
                close(y[1], -l2[0], &what);
            }
            "revolute" => {
                let r = range(name);
                let hinge = model.name_to_id(MjtObjBase::mjOBJ_JOINT, name).unwrap();
                assert_eq!(model.jnt_axis()[hinge], [0.0, -1.0, 0.0], "{name} axis");
                close(r[0], limit(0)[0], name);
                close(r[1], limit(0)[1], name);
            }
            "none" | "fixed" => assert!(Joint::from_name(name).is_none()),
            other => panic!("unexpected joint type {other}"),
        }
        if let Some(joint) = Joint::from_name(name) {
            let torque = num(j, "TorqueLim");
            for act in h.joint(joint).actuators.clone() {
                close(
                    h.actuators()[act].torque_limit,
                    torque,
                    &format!("{name} torque"),
                );
            }
        }
    }
    end_effectors.sort();
    let mut ours = h.end_effector_bodies().to_vec();
    ours.sort();
    assert_eq!(end_effectors, ours);

    for b in character["BodyDefs"].as_array().unwrap() {
        let name = b["Name"].as_str().unwrap();
        let body = h.body_id(name).unwrap();
        close(
            model.body_mass()[body],
            num(b, "Mass"),
            &format!("{name} mass"),
        );
        assert_eq!(model.body_geomnum()[body], 1, "{name}: one geom");
        let geom = model.body_geomadr()[body] as usize;
        let pos = to_mujoco(num(b, "AttachX"), num(b, "AttachY"), num(b, "AttachZ"));
        for (i, &expected) in pos.iter().enumerate() {
            close(
                model.geom_pos()[geom][i],
                expected,
                &format!("{name} geom pos[{i}]"),
            );
        }
        let p = [num(b, "Param0"), num(b, "Param1"), num(b, "Param2")];
        let size = model.geom_size()[geom];
        match b["Shape"].as_str().unwrap() {
            "sphere" => {
                assert_eq!(
                    model.geom_type()[geom],
                    MjtGeomBase::mjGEOM_SPHERE,
                    "{name}"
                );
                close(size[0], p[0] / 2.0, &format!("{name} radius"));
            }
            "capsule" => {
                assert_eq!(
                    model.geom_type()[geom],
                    MjtGeomBase::mjGEOM_CAPSULE,
                    "{name}"
                );
                close(size[0], p[0] / 2.0, &format!("{name} radius"));
                close(size[1], p[1] / 2.0, &format!("{name} half length"));
            }
            "box" => {
                assert_eq!(model.geom_type()[geom], MjtGeomBase::mjGEOM_BOX, "{name}");
                let half = to_mujoco(p[0] / 2.0, p[1] / 2.0, p[2] / 2.0).map(f64::abs);
                for i in 0..3 {
                    close(size[i], half[i], &format!("{name} half size[{i}]"));
                }
            }
            other => panic!("unexpected shape {other}"),
        }
    }

    for c in controller["PDControllers"].as_array().unwrap() {
        let name = c["Name"].as_str().unwrap();
        if let Some(joint) = Joint::from_name(name) {
            for act in h.joint(joint).actuators.clone() {
                close(h.actuators()[act].kp, num(c, "Kp"), &format!("{name} Kp"));
                close(h.actuators()[act].kd, num(c, "Kd"), &format!("{name} Kd"));
            }
        }
    }
}

#[test]
fn from_path_loads_the_asset_and_reports_missing_files() {
    let asset = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/humanoid3d.xml");
    let h = Humanoid::from_path(&asset).expect("assets/humanoid3d.xml loads");
    assert_eq!(h.nq(), 35);
    let missing = asset.with_file_name("no-such-model.xml");
    let err = Humanoid::from_path(&missing).unwrap_err();
    assert!(matches!(err, sim::SimError::Read { .. }), "{err}");
    assert!(err.to_string().contains("no-such-model.xml"), "{err}");
    // A model without the humanoid3d layout is rejected with the missing name.
    let err = Humanoid::from_xml_str(
        r#"<mujoco><worldbody><geom name="floor" type="plane" size="1 1 1"/></worldbody></mujoco>"#,
        "a bare floor",
    )
    .unwrap_err();
    assert!(matches!(err, sim::SimError::Layout(_)), "{err}");
    assert!(err.to_string().contains("root"), "{err}");
}
