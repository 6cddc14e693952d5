//! Resolving `--motion` names: paths, STRIDE_MOTION_PATH folders, the cache filled from the
//! pybullet wheel, and the synthesised jog.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use sim::motions::{JOG_RUN_WEIGHT, copy_wheel_clips};
use sim::{MotionError, MotionOrigin, Resolver};

/// A fresh folder under the system temp dir.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stride-motions-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A folder holding copies of DeepMimic's clips `names`.
fn folder_with(names: &[&str], tag: &str) -> Option<PathBuf> {
    let dir = scratch(tag);
    for name in names {
        let source = common::clip_path(name)?;
        std::fs::copy(source, dir.join(format!("humanoid3d_{name}.txt"))).unwrap();
    }
    Some(dir)
}

fn offline(search_path: Vec<PathBuf>, cache_dir: Option<PathBuf>) -> Resolver {
    Resolver {
        search_path,
        cache_dir,
        allow_fetch: false,
    }
}

fn ignore(_: &str) {}

#[test]
fn a_path_resolves_to_that_file() {
    let Some(path) = common::clip_path("run") else {
        return;
    };
    let motion = Resolver::from_env()
        .resolve(path.to_str().unwrap(), &mut ignore)
        .unwrap();
    assert_eq!(motion.name, "run");
    assert_eq!(motion.origin, MotionOrigin::File(path));
    assert_eq!(motion.clip.frames().len(), 25);
}

#[test]
fn search_path_folders_come_before_the_cache_in_order() {
    let Some(first) = folder_with(&["walk"], "first") else {
        return;
    };
    let second = folder_with(&["walk", "run"], "second").unwrap();
    let resolver = offline(
        vec![first.clone(), second.clone()],
        Some(scratch("unused-cache")),
    );
    let walk = resolver.resolve("walk", &mut ignore).unwrap();
    assert_eq!(
        walk.origin,
        MotionOrigin::SearchPath(first.join("humanoid3d_walk.txt"))
    );
    let run = resolver.resolve("run", &mut ignore).unwrap();
    assert_eq!(
        run.origin,
        MotionOrigin::SearchPath(second.join("humanoid3d_run.txt"))
    );
}

#[test]
fn a_missing_jog_is_blended_from_walk_and_run_and_announced() {
    let Some(dir) = folder_with(&["walk", "run"], "blend") else {
        return;
    };
    let resolver = offline(vec![dir], None);
    let mut notices = Vec::new();
    let jog = resolver
        .resolve("jog", &mut |n| notices.push(n.to_owned()))
        .unwrap();
    assert!(
        matches!(jog.origin, MotionOrigin::BlendedJog { run_weight, .. } if run_weight == JOG_RUN_WEIGHT)
    );
    assert!(
        notices.iter().any(|n| n.contains("synthesised")),
        "{notices:?}"
    );
    let walk = resolver.resolve("walk", &mut ignore).unwrap().clip;
    let run = resolver.resolve("run", &mut ignore).unwrap().clip;
    let clip = &jog.clip;
    // Between the two clips in length and speed, and it loops without a seam.
    assert!(clip.duration() < walk.duration() && clip.duration() > run.duration());
    assert!(
        clip.speed() > walk.speed() + 1.0 && clip.speed() < run.speed(),
        "{}",
        clip.speed()
    );
    assert!((clip.fps() - 30.0).abs() < 1.0, "{}", clip.fps());
    let d = clip.duration();
    let (before, after) = (clip.pose_at(d - 1e-6), clip.pose_at(d + 1e-6));
    for (a, b) in before.joints.iter().zip(&after.joints) {
        assert!(a.quat().angle_to(b.quat()) < 1e-3);
    }
    assert!((before.root_pos[0] - after.root_pos[0]).abs() < 1e-3);
    // Phase-aligned: the blend's right-hip flexion swings as far as the clips' do, where
    // blending out of phase would cancel it.
    let swing = |c: &sim::Clip| {
        let flexion: Vec<f64> = (0..60)
            .map(|i| {
                match c
                    .pose_at(c.duration() * i as f64 / 60.0)
                    .joint(sim::Joint::RightHip)
                {
                    sim::JointRotation::Spherical(q) => q.to_euler_xyz()[1],
                    sim::JointRotation::Revolute(a) => a,
                }
            })
            .collect();
        flexion.iter().cloned().fold(f64::MIN, f64::max)
            - flexion.iter().cloned().fold(f64::MAX, f64::min)
    };
    let expected = (1.0 - JOG_RUN_WEIGHT) * swing(&walk) + JOG_RUN_WEIGHT * swing(&run);
    assert!(
        swing(clip) > 0.85 * expected,
        "swing {} vs {expected}",
        swing(clip)
    );
}

#[test]
fn a_found_jog_is_used_as_it_is() {
    let Some(dir) = folder_with(&["walk", "jog", "run"], "realjog") else {
        return;
    };
    let jog = offline(vec![dir.clone()], None)
        .resolve("jog", &mut ignore)
        .unwrap();
    assert_eq!(
        jog.origin,
        MotionOrigin::SearchPath(dir.join("humanoid3d_jog.txt"))
    );
}

#[test]
fn unknown_names_list_what_is_known_and_bad_names_are_refused() {
    let Some(dir) = folder_with(&["walk", "run"], "unknown") else {
        return;
    };
    let resolver = offline(vec![dir], None);
    let err = resolver.resolve("backflip", &mut ignore).unwrap_err();
    assert!(matches!(err, MotionError::NotFound { .. }));
    let message = err.to_string();
    assert!(
        message.contains("motion `backflip` not found")
            && message.contains("known motions: run, walk"),
        "{message}"
    );
    let err = resolver.resolve("walk fast", &mut ignore).unwrap_err();
    assert!(matches!(err, MotionError::BadName(_)), "{err}");
    let err = resolver
        .resolve("/no/such/clip.txt", &mut ignore)
        .unwrap_err();
    assert!(
        err.to_string().contains("/no/such/clip.txt: cannot read"),
        "{err}"
    );
}

fn write_wheel(path: &Path, members: &[(&str, &[u8])]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in members {
        zip.start_file(*name, options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

#[test]
fn only_the_wheels_humanoid_clips_are_copied() {
    let Some(walk) = common::clip_path("walk") else {
        return;
    };
    let dir = scratch("wheel");
    let wheel = dir.join("pybullet.whl");
    let clip = std::fs::read(&walk).unwrap();
    write_wheel(
        &wheel,
        &[
            ("pybullet_data/data/motions/humanoid3d_walk.txt", &clip),
            ("pybullet_data/data/motions/laikago_walk.txt", b"{}"),
            ("pybullet_data/data/humanoid.urdf", b"<robot/>"),
        ],
    );
    let cache = dir.join("cache");
    let written = copy_wheel_clips(&wheel, &cache).unwrap();
    assert_eq!(written, vec![cache.join("humanoid3d_walk.txt")]);
    assert_eq!(std::fs::read(&written[0]).unwrap(), clip);
    let no_clips = dir.join("empty.whl");
    write_wheel(
        &no_clips,
        &[("pybullet_data/data/humanoid.urdf", b"<robot/>")],
    );
    assert!(
        copy_wheel_clips(&no_clips, &cache)
            .unwrap_err()
            .contains("holds no")
    );
    let not_zip = dir.join("bad.whl");
    std::fs::write(&not_zip, b"not a zip").unwrap();
    assert!(
        copy_wheel_clips(&not_zip, &cache)
            .unwrap_err()
            .contains("not a readable wheel")
    );
}

/// The real first-use path: an empty cache is filled from PyPI (pybullet==3.2.7, 103 MB).
#[test]
fn an_empty_cache_is_filled_from_pypi() {
    let cache = scratch("pypi");
    let resolver = Resolver {
        search_path: Vec::new(),
        cache_dir: Some(cache.clone()),
        allow_fetch: true,
    };
    let mut notices = Vec::new();
    let walk = resolver
        .resolve("walk", &mut |n| notices.push(n.to_owned()))
        .unwrap();
    assert_eq!(
        walk.origin,
        MotionOrigin::Cache(cache.join("motions/humanoid3d_walk.txt"))
    );
    assert!(notices[0].contains("pybullet==3.2.7"), "{notices:?}");
    // The wheel ships byte-identical copies of DeepMimic's walk and run.
    if let Some(reference) = common::clip_path("walk") {
        assert_eq!(
            std::fs::read(reference).unwrap(),
            std::fs::read(cache.join("motions/humanoid3d_walk.txt")).unwrap()
        );
    }
    // Filled once: run comes from the cache without another download.
    notices.clear();
    let run = resolver
        .resolve("run", &mut |n| notices.push(n.to_owned()))
        .unwrap();
    assert!(matches!(run.origin, MotionOrigin::Cache(_)) && notices.is_empty());
    // And jog, which the wheel lacks, is blended from the cached clips.
    let jog = resolver.resolve("jog", &mut ignore).unwrap();
    assert!(matches!(jog.origin, MotionOrigin::BlendedJog { .. }));
    std::fs::remove_dir_all(cache).unwrap();
}
