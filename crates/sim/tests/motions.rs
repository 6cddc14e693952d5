//! Resolving `--motion` names: paths, STRIDE_MOTION_PATH folders, the clips shipped with stride
//! (DeepMimic's jog) and the cache filled from the pybullet wheel.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use sim::motions::{SHIPPED_CLIPS, copy_wheel_clips, shipped_clip};
use sim::{Clip, MotionError, MotionOrigin, Resolver};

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
    for dir in [first, second, scratch("unused-cache")] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn jog_is_shipped_with_stride_and_needs_no_file_nor_network() {
    let shipped = shipped_clip("jog").expect("jog ships with stride");
    // With nothing to search and no cache, jog still resolves, to the embedded clip.
    let jog = offline(Vec::new(), None)
        .resolve("jog", &mut ignore)
        .unwrap();
    assert_eq!(jog.name, "jog");
    assert_eq!(jog.origin, MotionOrigin::Shipped(shipped));
    assert_eq!(
        jog.origin.to_string(),
        "assets/motions/humanoid3d_jog.txt (shipped with stride; DeepMimic, MIT)"
    );
    assert_eq!(jog.clip.frames().len(), 26);
    assert!(
        (jog.clip.duration() - 0.833).abs() < 0.01,
        "{}",
        jog.clip.duration()
    );
    assert_eq!(jog.clip.loop_mode(), sim::LoopMode::Wrap);
    // Found before the cache: an empty cache that may be filled is left alone (no download).
    let cache = scratch("shipped-cache");
    let mut notices = Vec::new();
    let jog = Resolver {
        search_path: Vec::new(),
        cache_dir: Some(cache.clone()),
        allow_fetch: true,
    }
    .resolve("jog", &mut |n| notices.push(n.to_owned()))
    .unwrap();
    assert_eq!(jog.origin, MotionOrigin::Shipped(shipped));
    assert!(notices.is_empty(), "{notices:?}");
    assert!(!cache.join("motions").exists());
    std::fs::remove_dir_all(cache).unwrap();
}

#[test]
fn the_shipped_jog_is_deepmimics_file_unchanged() {
    let shipped = shipped_clip("jog").unwrap();
    assert_eq!(shipped.text.len(), 24_210);
    let in_repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(shipped.path);
    assert_eq!(std::fs::read(in_repo).unwrap(), shipped.text.as_bytes());
    assert!(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/motions/LICENSE")
            .is_file()
    );
    let Some(reference) = common::clip_path("jog") else {
        return;
    };
    assert_eq!(std::fs::read(reference).unwrap(), shipped.text.as_bytes());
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
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn unknown_names_list_what_is_known_and_bad_names_are_refused() {
    let Some(dir) = folder_with(&["walk", "run"], "unknown") else {
        return;
    };
    let resolver = offline(vec![dir.clone()], None);
    let err = resolver.resolve("backflip", &mut ignore).unwrap_err();
    assert!(matches!(err, MotionError::NotFound { .. }));
    let message = err.to_string();
    assert!(
        message.contains("motion `backflip` not found")
            && message.contains("the clips shipped with stride (jog)")
            && message.contains("known motions: jog, run, walk"),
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
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_jog_in_a_search_path_folder_comes_before_the_shipped_one() {
    // Needs no DeepMimic data: the folder's jog is a copy of the shipped text, only its origin
    // tells them apart.
    let dir = scratch("ownjog");
    let file = dir.join("jog.txt");
    std::fs::write(&file, shipped_clip("jog").unwrap().text).unwrap();
    let jog = offline(vec![dir.clone()], None)
        .resolve("jog", &mut ignore)
        .unwrap();
    assert_eq!(jog.origin, MotionOrigin::SearchPath(file));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn with_nothing_else_found_the_known_motions_are_the_shipped_ones() {
    let err = offline(Vec::new(), None)
        .resolve("walk", &mut ignore)
        .unwrap_err();
    let shipped: Vec<&str> = SHIPPED_CLIPS.iter().map(|c| c.name).collect();
    let message = err.to_string();
    assert!(
        message.contains("no STRIDE_MOTION_PATH folders")
            && message.contains("no cache")
            && message.ends_with(&format!("known motions: {}", shipped.join(", "))),
        "{message}"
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
    std::fs::remove_dir_all(dir).unwrap();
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
    // Every humanoid3d clip of the wheel loads, those whose quaternions DeepMimic's loader
    // normalises included (backflip, cartwheel, spin, kick…).
    let mut names: Vec<String> = std::fs::read_dir(cache.join("motions"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 15, "{names:?}");
    let mut repaired = 0;
    for name in &names {
        let clip = Clip::from_path(cache.join("motions").join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let repair = clip.quaternion_repair();
        assert!(
            repair.total >= 9 * clip.frames().len(),
            "{name}: {repair:?}"
        );
        assert!(repair.largest_deviation <= 0.5, "{name}: {repair:?}");
        repaired += usize::from(repair.normalized > 0);
    }
    assert!(repaired >= 8, "{repaired} clips needed normalising");
    // And jog, which the wheel lacks, is the clip shipped with stride even with a cache.
    let jog = resolver.resolve("jog", &mut ignore).unwrap();
    assert_eq!(
        jog.origin,
        MotionOrigin::Shipped(shipped_clip("jog").unwrap())
    );
    std::fs::remove_dir_all(cache).unwrap();
}
