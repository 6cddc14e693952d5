//! The policies shipped with stride: walk, jog and run, each trained with the default
//! configuration at its motion's default budget (seed 0) and exported with `stride export`
//! into `assets/policies/` (the model card, `assets/policies/README.md`, has each one's command,
//! commit and `stride eval` figures). They are built into the binary, so `stride render jog
//! --policy pretrained` and `stride eval --policy pretrained --motion jog` work right after the
//! build, from any folder and without training; they run through tract from their exported
//! files as any exported policy does.

use std::path::PathBuf;

use crate::error::bad_input;
use crate::export::ExportedPolicy;

/// What `--policy` takes for the shipped policy of the motion named beside it.
pub const PRETRAINED: &str = "pretrained";

/// The motion a shipped policy runs when none is named.
pub const DEFAULT_MOTION: &str = "jog";

/// The shipped policies: motion, ONNX file, contract.
const SHIPPED: [(&str, &[u8], &str); 3] = [
    (
        "walk",
        include_bytes!("../assets/policies/walk.onnx"),
        include_str!("../assets/policies/walk.json"),
    ),
    (
        "jog",
        include_bytes!("../assets/policies/jog.onnx"),
        include_str!("../assets/policies/jog.json"),
    ),
    (
        "run",
        include_bytes!("../assets/policies/run.onnx"),
        include_str!("../assets/policies/run.json"),
    ),
];

/// The shipped policy of `motion`, checked and loaded as `eval --policy` loads a file; the
/// error names the shipped ones (the caller names its flag).
pub fn load(motion: &str) -> anyhow::Result<(ExportedPolicy, PathBuf)> {
    let Some((_, onnx, contract)) = SHIPPED.iter().find(|(m, _, _)| *m == motion) else {
        let names: Vec<&str> = SHIPPED.iter().map(|(m, _, _)| *m).collect();
        return Err(bad_input(format!(
            "no policy is shipped for `{motion}`; the shipped ones are \
             {} (train one with `stride train --motion {motion}`)",
            names.join(", ")
        )));
    };
    // Named as the files in the repository are, for messages.
    let path = PathBuf::from(format!("assets/policies/{motion}.onnx"));
    Ok((ExportedPolicy::from_bytes(onnx, contract, &path)?, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_policy_loads_and_others_are_named() {
        for (motion, _, _) in SHIPPED {
            let (policy, _) = load(motion).unwrap();
            assert_eq!(policy.contract.observation.len(), sim::OBS_DIM);
        }
        let message = load("cartwheel").err().unwrap().to_string();
        assert!(message.contains("walk, jog, run"), "{message}");
    }
}
