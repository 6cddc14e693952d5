//! The clip reader survives generated inputs: random bytes and mutated clips never panic or
//! hang, and every refusal names the file. Counts: `STRIDE_FUZZ_CASES` (see `common/fuzz.rs`).

mod common;

use common::fuzz::survive;
use sim::Clip;

#[test]
fn fuzz_clip_json_never_panics_and_names_the_file() {
    let jog = sim::motions::shipped_clip("jog").unwrap().text.as_bytes();
    let small = br#"{"Loop": "none", "Frames": [
[0.5, 0, 0.85, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0.3, 1, 0, 0, 0, 1, 0, 0, 0, 0.2, 1, 0, 0, 0, 1, 0, 0, 0, -0.1, 1, 0, 0, 0, 0.4],
[0, 0.1, 0.85, 0, 0.9, 0, 0.1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0.3, 1, 0, 0, 0, 1, 0, 0, 0, 0.2, 1, 0, 0, 0, 1, 0, 0, 0, -0.1, 1, 0, 0, 0, 0.4]
]}"#;
    survive("clip", 1, &[jog, small], &[], |bytes| {
        let text = String::from_utf8_lossy(bytes);
        match Clip::from_json_str(&text, "fuzz.txt") {
            Ok(clip) => {
                // What loads is usable: every sample of it is finite.
                let pose = clip.pose_at(clip.duration() * 0.5);
                assert!(pose.root_pos.iter().all(|x| x.is_finite()));
            }
            Err(e) => assert!(e.to_string().starts_with("fuzz.txt: "), "{e}"),
        }
    });
}
