//! What each number of the policy observation is — its name, unit and frame — in the order
//! [`OBS_DIM`]'s table gives and `features::write_policy_obs` writes. An exported policy's
//! contract lists it, and a program running that policy elsewhere (or a later stride) compares
//! it with its own before trusting the file.

use super::{NUM_BODIES, OBS_DIM, STEER_OBS_DIM};
use crate::Humanoid;

/// One number of the policy observation.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ObservationEntry {
    /// Its index in the observation.
    pub index: usize,
    /// What it is, e.g. `chest.position.x`, `root.rotation.normal.z`, `phase.sin`.
    pub name: String,
    /// `m`, `m/s`, `rad/s` or `1` (a unit vector's component, a cosine or sine).
    pub unit: String,
    /// `world` (the height above the floor), `heading` (the root's heading frame: x along the
    /// root's facing projected on the floor, z up; positions relative to the root) or `clip`
    /// (the clip's phase φ in [0, 1) as sin 2πφ and cos 2πφ; and with
    /// [`super::EnvConfig::observe_clip`], `clip.NAME`: 1 when the episode imitates that clip
    /// of the set, else 0). A steered environment's command (`command.direction.*`) is the
    /// commanded direction of travel in the heading frame.
    pub frame: String,
}

/// The policy observation's layout for `humanoid` (its body names, in model order): the
/// imitation's [`OBS_DIM`] numbers, then one a clip of `observed_clips` (the set's names, in
/// order, with [`super::EnvConfig::observe_clip`]; empty without), then steering's
/// [`STEER_OBS_DIM`] when `steered`.
pub fn observation_layout(
    humanoid: &Humanoid,
    observed_clips: &[String],
    steered: bool,
) -> Vec<ObservationEntry> {
    let root = humanoid.root_body();
    let bodies: Vec<String> = (root..root + NUM_BODIES)
        .map(|b| humanoid.body_name(b).unwrap_or("body").to_owned())
        .collect();
    let mut out = Vec::with_capacity(OBS_DIM + observed_clips.len() + STEER_OBS_DIM);
    let mut push = |name: String, unit: &str, frame: &str| {
        out.push(ObservationEntry {
            index: out.len(),
            name,
            unit: unit.to_owned(),
            frame: frame.to_owned(),
        });
    };
    push("root.height".into(), "m", "world");
    for body in &bodies[1..] {
        for axis in ["x", "y", "z"] {
            push(format!("{body}.position_from_root.{axis}"), "m", "heading");
        }
    }
    for body in &bodies {
        for part in ["tangent", "normal"] {
            for axis in ["x", "y", "z"] {
                push(format!("{body}.rotation.{part}.{axis}"), "1", "heading");
            }
        }
    }
    for body in &bodies {
        for axis in ["x", "y", "z"] {
            push(format!("{body}.linear_velocity.{axis}"), "m/s", "heading");
        }
    }
    for body in &bodies {
        for axis in ["x", "y", "z"] {
            push(
                format!("{body}.angular_velocity.{axis}"),
                "rad/s",
                "heading",
            );
        }
    }
    push("reference_root.offset.x".into(), "m", "heading");
    push("reference_root.offset.y".into(), "m", "heading");
    push("reference_root.heading.cos".into(), "1", "heading");
    push("reference_root.heading.sin".into(), "1", "heading");
    push("phase.sin".into(), "1", "clip");
    push("phase.cos".into(), "1", "clip");
    for clip in observed_clips {
        push(format!("clip.{clip}"), "1", "clip");
    }
    if steered {
        push("command.direction.cos".into(), "1", "heading");
        push("command.direction.sin".into(), "1", "heading");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_names_every_number_once_at_the_table_offsets() {
        let humanoid = Humanoid::new().unwrap();
        let layout = observation_layout(&humanoid, &[], false);
        assert_eq!(layout.len(), OBS_DIM);
        assert!(layout.iter().enumerate().all(|(i, e)| e.index == i));
        let names: std::collections::HashSet<&str> =
            layout.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names.len(), OBS_DIM, "a name is used twice");
        // The offsets of OBS_DIM's table.
        for (index, name) in [
            (0, "root.height"),
            (1, "chest.position_from_root.x"),
            (43, "root.rotation.tangent.x"),
            (133, "root.linear_velocity.x"),
            (178, "root.angular_velocity.x"),
            (223, "reference_root.offset.x"),
            (225, "reference_root.heading.cos"),
            (227, "phase.sin"),
        ] {
            assert_eq!(layout[index].name, name, "index {index}");
        }
        let steered = observation_layout(&humanoid, &[], true);
        assert_eq!(steered.len(), OBS_DIM + STEER_OBS_DIM);
        assert_eq!(steered[..OBS_DIM], layout[..]);
        assert_eq!(steered[OBS_DIM].name, "command.direction.cos");
        assert_eq!(steered[OBS_DIM + 1].name, "command.direction.sin");
        // A dataset's clips, when observed, come between the imitation's and the command.
        let clips = ["walk".to_owned(), "jog".to_owned()];
        let named = observation_layout(&humanoid, &clips, true);
        let names: Vec<&str> = named[OBS_DIM..].iter().map(|e| e.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "clip.walk",
                "clip.jog",
                "command.direction.cos",
                "command.direction.sin"
            ]
        );
        assert!(named.iter().enumerate().all(|(i, e)| e.index == i));
    }
}
