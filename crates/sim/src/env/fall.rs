//! What counts as a fall: which bodies end an episode when they touch the floor.
//!
//! An episode ends as a failure when a body touches the floor that the rule names
//! ([`FallContact`]). Three rules: every body but the feet ([`FallContact::NonFoot`], right
//! for locomotion); DeepMimic's character file, which marks only root, chest and neck
//! `EnableFallContact` ([`FallContact::DeepMimic`]); and the default, read from the clip
//! ([`FallContact::Clip`]): every body but the feet, except those that the clip itself puts on
//! the floor. A cartwheel puts its hands down and a roll its back, so those bodies may touch in
//! those clips, while a walk, whose only floor contacts are its feet, keeps the non-foot rule.
//! The clip's contacts are measured, not named: the reference is posed at every frame of the
//! clip, lifted as a reset lifts it when a geom would start below the floor, and a body whose
//! lowest point comes within [`CLIP_CONTACT_MARGIN`] of the floor in any frame may touch
//! ([`clip_floor_clearance`]). A set of clips measures each clip apart.

use crate::clip::Clip;
use crate::humanoid::{BodyId, Humanoid};

use super::NUM_BODIES;
use super::features::Data;

/// A body of a clip's reference that comes this close to the floor (metres) touches it, for
/// [`FallContact::Clip`]. Below 5 cm: in no clip that stays on its feet does a knee's body (the
/// shin's capsule) come closer than 5.0 cm (0.050–0.080 m over DeepMimic's clips), and a shin
/// on the floor is a fall for any clip that does not kneel.
pub const CLIP_CONTACT_MARGIN: f64 = 0.03;

/// Which bodies' floor contact ends an episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum FallContact {
    /// Every body but the feet, except those the clip puts on the floor.
    #[default]
    Clip,
    /// Every body but the two feet.
    NonFoot,
    /// Root, chest and neck (DeepMimic's `EnableFallContact`).
    #[cfg_attr(feature = "serde", serde(rename = "deepmimic"))]
    DeepMimic,
}

/// The bodies DeepMimic's `humanoid3d.txt` sets `EnableFallContact` on.
const DEEPMIMIC_FALL_BODIES: [&str; 3] = ["root", "chest", "neck"];

/// For each body id (the world at 0 included), whether its floor contact is a fall.
pub type FallBodies = [bool; NUM_BODIES + 1];

/// The bodies whose floor contact ends an episode of `clip` under `rule`.
pub fn fall_bodies(humanoid: &Humanoid, clip: &Clip, rule: FallContact) -> FallBodies {
    let mut falls = [false; NUM_BODIES + 1];
    match rule {
        FallContact::NonFoot | FallContact::Clip => {
            for (body, fall) in falls.iter_mut().enumerate().skip(humanoid.root_body()) {
                *fall = !humanoid.foot_bodies().contains(&body);
            }
            if rule == FallContact::Clip {
                for (body, clearance) in clip_floor_clearance(humanoid, clip).iter().enumerate() {
                    if *clearance < CLIP_CONTACT_MARGIN {
                        falls[body] = false;
                    }
                }
            }
        }
        FallContact::DeepMimic => {
            for name in DEEPMIMIC_FALL_BODIES {
                if let Some(body) = humanoid.body_id(name) {
                    falls[body] = true;
                }
            }
        }
    }
    falls
}

/// Each body's smallest height above the floor over the frames of `clip` (metres; the lowest
/// point of its geoms, `inf` for a body without geoms), with each frame's pose lifted as
/// [`super::Env::reset_at`] lifts it when a geom would start below the floor.
pub fn clip_floor_clearance(humanoid: &Humanoid, clip: &Clip) -> [f64; NUM_BODIES + 1] {
    let mut data: Data = humanoid.new_data();
    let mut clearance = [f64::INFINITY; NUM_BODIES + 1];
    let mut bottoms = [f64::INFINITY; NUM_BODIES + 1];
    for pose in clip.frames() {
        pose.write_qpos(humanoid, data.qpos_mut());
        data.kinematics();
        humanoid.body_bottoms(&data, &mut bottoms);
        // The lowest point of the character (the world body, 0, has no geoms of its own).
        let lowest = bottoms[1..].iter().copied().fold(f64::INFINITY, f64::min);
        let lift = (-lowest).max(0.0);
        for (c, b) in clearance.iter_mut().zip(&bottoms) {
            *c = c.min(b + lift);
        }
    }
    clearance[0] = f64::INFINITY;
    clearance
}

/// The first body in `data`'s floor contacts that `falls` marks, if any touches (valid after
/// a step). Allocation-free: the environment asks after every physics step.
pub(super) fn fall_contact(humanoid: &Humanoid, data: &Data, falls: &FallBodies) -> Option<BodyId> {
    humanoid
        .ground_contact_body_iter(data)
        .find(|&body: &BodyId| falls.get(body).copied().unwrap_or(true))
}
