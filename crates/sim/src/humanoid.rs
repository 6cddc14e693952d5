//! The loaded humanoid model and its index tables.

use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

use crate::HUMANOID3D_XML;
use crate::error::SimError;
use crate::joint::{Joint, JointKind};

/// Index of a body in the MuJoCo model (`xpos()[id]`, `body_mass()[id]`, ...).
pub type BodyId = usize;
/// Index of a geom in the MuJoCo model.
pub type GeomId = usize;

/// Where one DeepMimic joint lives in the MuJoCo state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointIndex {
    /// The DeepMimic joint.
    pub joint: Joint,
    /// The body the joint moves (named like the joint).
    pub body: BodyId,
    /// Its hinge angles in `qpos`: three (x, y, z) for spherical joints, one for revolute.
    pub qpos: Range<usize>,
    /// Its hinge velocities in `qvel`, in the same order.
    pub qvel: Range<usize>,
    /// The actuators (and `ctrl` entries) that drive those hinges, in the same order.
    pub actuators: Range<usize>,
}

/// One position actuator: a PD controller on one hinge.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorInfo {
    /// Actuator name, equal to the hinge name (`chest_x`, ..., `right_knee`, ...).
    pub name: String,
    /// The DeepMimic joint the hinge belongs to.
    pub joint: Joint,
    /// Which hinge of the joint: 0, 1, 2 = x, y, z for spherical joints; 0 for revolute.
    pub axis: usize,
    /// MuJoCo joint id of the hinge.
    pub hinge: usize,
    /// The hinge's `qpos` index.
    pub qpos: usize,
    /// The hinge's `qvel` index.
    pub qvel: usize,
    /// Proportional gain (N·m/rad), DeepMimic's Kp.
    pub kp: f64,
    /// Derivative gain (N·m·s/rad), DeepMimic's Kd, modelled as joint damping.
    pub kd: f64,
    /// Torque limit (N·m), symmetric; infinite if the actuator is not force-limited.
    pub torque_limit: f64,
    /// The hinge's range `[low, high]` in radians, as the model declares it (infinite for a
    /// hinge the model leaves unlimited). It chooses each clip's Euler angles
    /// ([`EulerTrack`](crate::clip::EulerTrack)) whether or not MuJoCo enforces it.
    pub range: [f64; 2],
    /// Whether MuJoCo holds the hinge within `range` (and the environment its PD targets);
    /// see [`JointLimits`].
    pub limited: bool,
}

impl ActuatorInfo {
    /// Where the environment clamps this hinge's PD target: its range where MuJoCo holds the
    /// hinge within it (a target past a limit would only push into it), anywhere for a free
    /// hinge (DeepMimic's spherical joints take any target rotation).
    pub fn target_range(&self) -> [f64; 2] {
        if self.limited {
            self.range
        } else {
            [f64::NEG_INFINITY, f64::INFINITY]
        }
    }
}

/// Which hinges MuJoCo holds within their ranges.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum JointLimits {
    /// Every hinge the model gives a range: the three hinges of each spherical joint too, and
    /// PD targets are clamped into the ranges.
    #[default]
    Hinges,
    /// DeepMimic's: the knees and elbows only. DeepMimic builds a limit constraint for its
    /// revolute joints alone; its spherical joints (here three hinges each) turn freely and
    /// their PD targets are any rotation, the ranges (its `LimLow`/`LimHigh`) bounding only
    /// how its actions are scaled.
    DeepMimic,
}

/// DeepMimic's humanoid3d loaded in MuJoCo, with named index tables.
///
/// The model is kept behind an [`Arc`], so that any number of [`MjData`] made with
/// [`Humanoid::new_data`] can share it across threads.
#[derive(Debug, Clone)]
pub struct Humanoid {
    model: Arc<MjModel>,
    joints: Vec<JointIndex>,
    actuators: Vec<ActuatorInfo>,
    root_body: BodyId,
    floor: GeomId,
    feet: [BodyId; 2],
    end_effectors: [BodyId; 4],
}

/// `qpos` entries of the free root joint: position (3) then quaternion w, x, y, z (4).
pub(crate) const ROOT_QPOS: Range<usize> = 0..7;
/// `qvel` entries of the free root joint: linear (3) then angular (3) velocity.
pub(crate) const ROOT_QVEL: Range<usize> = 0..6;

impl Humanoid {
    /// Loads the embedded model ([`HUMANOID3D_XML`]).
    pub fn new() -> Result<Self, SimError> {
        Self::from_xml_str(HUMANOID3D_XML, "the embedded humanoid3d.xml")
    }

    /// Loads an MJCF file with the same layout (names, joint types and order) as
    /// `assets/humanoid3d.xml`, e.g. a tuned copy of it.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        // Reading the file first gives a clear error for a missing file; loading from the
        // string resolves no relative asset paths, which this model does not use.
        let xml = std::fs::read_to_string(path).map_err(|source| SimError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_xml_str(&xml, &path.display().to_string())
    }

    /// Loads MJCF text; `source_name` names it in error messages.
    pub fn from_xml_str(xml: &str, source_name: &str) -> Result<Self, SimError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| SimError::Load {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        Self::from_model(model)
    }

    /// Wraps an already loaded model, checking its layout and building the index tables.
    pub fn from_model(model: MjModel) -> Result<Self, SimError> {
        let layout = |msg: String| SimError::Layout(msg);
        let body = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| layout(format!("no body named `{name}`")))
        };
        let hinge = |name: &str| -> Result<usize, SimError> {
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or_else(|| layout(format!("no joint named `{name}`")))?;
            if model.jnt_type()[id] != MjtJoint::mjJNT_HINGE {
                return Err(layout(format!("joint `{name}` is not a hinge")));
            }
            Ok(id)
        };

        let root_body = body("root")?;
        let root_joint = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, "root")
            .ok_or_else(|| layout("no joint named `root`".into()))?;
        if model.jnt_type()[root_joint] != MjtJoint::mjJNT_FREE
            || model.jnt_qposadr()[root_joint] != 0
            || model.jnt_dofadr()[root_joint] != 0
        {
            return Err(layout(
                "`root` must be the first joint, a free joint".into(),
            ));
        }
        let floor = model
            .name_to_id(MjtObjBase::mjOBJ_GEOM, "floor")
            .ok_or_else(|| layout("no geom named `floor`".into()))?;

        let nu = model.nu() as usize;
        let mut actuator_of_hinge = vec![None; model.njnt() as usize];
        for act in 0..nu {
            if model.actuator_trntype()[act] != MjtTrn::mjTRN_JOINT {
                return Err(layout(format!("actuator {act} does not drive a joint")));
            }
            let target = model.actuator_trnid()[act][0] as usize;
            actuator_of_hinge[target] = Some(act);
        }

        let mut joints = Vec::with_capacity(Joint::ALL.len());
        let mut actuators: Vec<Option<ActuatorInfo>> = vec![None; nu];
        for joint in Joint::ALL {
            let names = joint.hinge_names();
            let mut qpos = Vec::with_capacity(names.len());
            let mut acts = Vec::with_capacity(names.len());
            for (axis, name) in names.iter().enumerate() {
                let id = hinge(name)?;
                let q = model.jnt_qposadr()[id] as usize;
                let v = model.jnt_dofadr()[id] as usize;
                if q != v + 1 {
                    return Err(layout(format!(
                        "hinge `{name}`: qpos {q} is not qvel {v} + 1"
                    )));
                }
                let act = actuator_of_hinge[id]
                    .ok_or_else(|| layout(format!("no actuator drives hinge `{name}`")))?;
                if act + ROOT_QPOS.end != q {
                    return Err(layout(format!(
                        "actuator {act} drives `{name}` at qpos {q}; actuators must follow qpos order"
                    )));
                }
                let act_name = model
                    .id_to_name(MjtObjBase::mjOBJ_ACTUATOR, act)
                    .unwrap_or(name)
                    .to_string();
                let gain = model.actuator_gainprm()[act][0];
                let bias = model.actuator_biasprm()[act];
                if gain <= 0.0 || (bias[1] + gain).abs() > 1e-9 * gain || bias[0] != 0.0 {
                    return Err(layout(format!(
                        "actuator `{act_name}` is not a position actuator (kp > 0, bias -kp·q)"
                    )));
                }
                // The environment applies the limit to the whole PD torque itself
                // (`TorqueLimit`); MuJoCo clamping the proportional part too would bound it
                // twice.
                if model.actuator_forcelimited()[act] {
                    return Err(layout(format!(
                        "actuator `{act_name}` is force-limited; give its torque limit as \
                         `forcerange` with forcelimited=\"false\" (stride applies it)"
                    )));
                }
                let torque_limit = match model.actuator_forcerange()[act] {
                    [0.0, 0.0] => f64::INFINITY,
                    [lo, hi] => hi.min(-lo),
                };
                let range = if model.jnt_limited()[id] {
                    model.jnt_range()[id]
                } else {
                    [f64::NEG_INFINITY, f64::INFINITY]
                };
                actuators[act] = Some(ActuatorInfo {
                    name: act_name,
                    joint,
                    axis,
                    hinge: id,
                    qpos: q,
                    qvel: v,
                    kp: gain,
                    kd: model.dof_damping()[v],
                    torque_limit,
                    range,
                    limited: model.jnt_limited()[id],
                });
                qpos.push(q);
                acts.push(act);
            }
            let first = qpos[0];
            if qpos.iter().enumerate().any(|(i, &q)| q != first + i) {
                return Err(layout(format!(
                    "the hinges of `{joint}` are not consecutive in qpos"
                )));
            }
            joints.push(JointIndex {
                joint,
                body: body(joint.name())?,
                qpos: first..first + qpos.len(),
                qvel: first - 1..first - 1 + qpos.len(),
                actuators: acts[0]..acts[0] + acts.len(),
            });
        }
        let actuators = actuators
            .into_iter()
            .enumerate()
            .map(|(act, info)| {
                info.ok_or_else(|| layout(format!("actuator {act} drives no humanoid3d hinge")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let nq = model.nq() as usize;
        let nv = model.nv() as usize;
        if nq != ROOT_QPOS.end + nu || nv != ROOT_QVEL.end + nu {
            return Err(layout(format!(
                "nq = {nq}, nv = {nv}, nu = {nu}: expected nq = 7 + nu and nv = 6 + nu"
            )));
        }

        let feet = [body("right_ankle")?, body("left_ankle")?];
        let end_effectors = [feet[0], feet[1], body("right_wrist")?, body("left_wrist")?];
        Ok(Self {
            model: Arc::new(model),
            joints,
            actuators,
            root_body,
            floor,
            feet,
            end_effectors,
        })
    }

    /// This humanoid with `limits`' hinges held within their ranges and the others free
    /// (their ranges still declared). A hinge the model leaves unlimited stays free.
    pub fn with_joint_limits(&self, limits: JointLimits) -> Humanoid {
        let mut humanoid = self.clone();
        let mut model = (*self.model).clone();
        for joint in &self.joints {
            let keep = match limits {
                JointLimits::Hinges => true,
                JointLimits::DeepMimic => joint.joint.kind() == JointKind::Revolute,
            };
            for actuator in &mut humanoid.actuators[joint.actuators.clone()] {
                actuator.limited = keep && actuator.range.iter().all(|r| r.is_finite());
                model.jnt_limited_mut()[actuator.hinge] = actuator.limited;
            }
        }
        humanoid.model = Arc::new(model);
        humanoid
    }

    /// The MuJoCo model.
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    /// The MuJoCo model, for changing options or parameters (e.g. `opt_mut().timestep`).
    /// If [`MjData`] made earlier still share the model, this `Humanoid` gets its own copy.
    pub fn model_mut(&mut self) -> &mut MjModel {
        Arc::make_mut(&mut self.model)
    }

    /// A new simulation state for this model (at the model's default pose, `qpos0`:
    /// the zero pose standing on the floor).
    pub fn new_data(&self) -> MjData<Arc<MjModel>> {
        MjData::new(Arc::clone(&self.model))
    }

    /// Number of generalized coordinates (35).
    pub fn nq(&self) -> usize {
        self.model.nq() as usize
    }

    /// Number of degrees of freedom (34).
    pub fn nv(&self) -> usize {
        self.model.nv() as usize
    }

    /// Number of actuators (28), one per hinge, in `qpos` order: actuator `i` drives
    /// `qpos[7 + i]` and `qvel[6 + i]`.
    pub fn nu(&self) -> usize {
        self.model.nu() as usize
    }

    /// Physics time step in seconds (1/120 for the embedded model).
    pub fn timestep(&self) -> f64 {
        self.model.opt().timestep
    }

    /// `qpos` entries of the free root joint: position x, y, z then quaternion w, x, y, z.
    pub fn root_qpos(&self) -> Range<usize> {
        ROOT_QPOS
    }

    /// `qvel` entries of the free root joint: linear then angular velocity (world frame for
    /// the linear part, body frame for the angular part, as MuJoCo defines them).
    pub fn root_qvel(&self) -> Range<usize> {
        ROOT_QVEL
    }

    /// The root (pelvis) body.
    pub fn root_body(&self) -> BodyId {
        self.root_body
    }

    /// All moving DeepMimic joints, in [`Joint::ALL`] (clip) order.
    pub fn joints(&self) -> &[JointIndex] {
        &self.joints
    }

    /// The index entry of one joint.
    pub fn joint(&self, joint: Joint) -> &JointIndex {
        // `joints` is built in `Joint::ALL` order, which is the enum's declaration order.
        &self.joints[joint as usize]
    }

    /// All actuators, in actuator (= hinge `qpos`) order.
    pub fn actuators(&self) -> &[ActuatorInfo] {
        &self.actuators
    }

    /// Proportional gains of all actuators, in actuator order.
    pub fn kp(&self) -> Vec<f64> {
        self.actuators.iter().map(|a| a.kp).collect()
    }

    /// Torque limits of all actuators, in actuator order.
    pub fn torque_limits(&self) -> Vec<f64> {
        self.actuators.iter().map(|a| a.torque_limit).collect()
    }

    /// The floor plane geom.
    pub fn floor_geom(&self) -> GeomId {
        self.floor
    }

    /// The foot bodies: right ankle, left ankle.
    pub fn foot_bodies(&self) -> [BodyId; 2] {
        self.feet
    }

    /// DeepMimic's end effectors: right ankle, left ankle, right wrist, left wrist.
    pub fn end_effector_bodies(&self) -> [BodyId; 4] {
        self.end_effectors
    }

    /// The id of a body by name (`root`, `chest`, ..., `right_wrist`, ...).
    pub fn body_id(&self, name: &str) -> Option<BodyId> {
        self.model.name_to_id(MjtObjBase::mjOBJ_BODY, name)
    }

    /// The name of a body.
    pub fn body_name(&self, body: BodyId) -> Option<&str> {
        self.model.id_to_name(MjtObjBase::mjOBJ_BODY, body)
    }

    /// Total mass of the character in kilograms (45 for the embedded model).
    pub fn total_mass(&self) -> f64 {
        self.model.body_mass().iter().sum()
    }

    /// Puts the character in the zero pose (all hinges 0, upright, facing +x) with the root at
    /// `(x, y, root_height)` and zero velocity. Call a pipeline function (`forward`,
    /// `kinematics`) afterwards before reading positions or contacts.
    pub fn set_zero_pose<M: ModelType>(
        &self,
        data: &mut MjData<M>,
        x: f64,
        y: f64,
        root_height: f64,
    ) {
        let qpos = data.qpos_mut();
        qpos.fill(0.0);
        qpos[..7].copy_from_slice(&[x, y, root_height, 1.0, 0.0, 0.0, 0.0]);
        data.qvel_mut().fill(0.0);
    }

    /// Height of the lowest point of the character's geoms (not the floor) at the positions in
    /// `data` (run `kinematics` or `forward` first). Handles the shapes this model uses
    /// (spheres, capsules, boxes) exactly and bounds any other shape by its bounding sphere.
    pub fn lowest_point<M: ModelType>(&self, data: &MjData<M>) -> f64 {
        let geom_body = self.model.geom_bodyid();
        (0..self.model.ngeom() as usize)
            .filter(|&geom| geom != self.floor && geom_body[geom] != 0)
            .map(|geom| self.geom_bottom(data, geom))
            .fold(f64::INFINITY, f64::min)
    }

    /// Height of the lowest point of each foot's geoms, `[right, left]` (as
    /// [`Humanoid::foot_bodies`]), at the positions in `data`.
    pub fn foot_heights<M: ModelType>(&self, data: &MjData<M>) -> [f64; 2] {
        let geom_body = self.model.geom_bodyid();
        self.feet.map(|foot| {
            (0..self.model.ngeom() as usize)
                .filter(|&geom| geom_body[geom] as usize == foot)
                .map(|geom| self.geom_bottom(data, geom))
                .fold(f64::INFINITY, f64::min)
        })
    }

    /// The lowest world height of one geom: exact for spheres, capsules and boxes, the
    /// bounding sphere for any other shape.
    fn geom_bottom<M: ModelType>(&self, data: &MjData<M>, geom: GeomId) -> f64 {
        let model = &self.model;
        let pos = data.geom_xpos()[geom];
        let mat = data.geom_xmat()[geom];
        let size = model.geom_size()[geom];
        // Row 2 of the rotation matrix: the world z component of the geom's local axes.
        let zrow = [mat[6], mat[7], mat[8]];
        match model.geom_type()[geom] {
            MjtGeomBase::mjGEOM_SPHERE => pos[2] - size[0],
            MjtGeomBase::mjGEOM_CAPSULE => pos[2] - (zrow[2] * size[1]).abs() - size[0],
            MjtGeomBase::mjGEOM_BOX => {
                pos[2] - (0..3).map(|i| (zrow[i] * size[i]).abs()).sum::<f64>()
            }
            _ => pos[2] - model.geom_rbound()[geom],
        }
    }

    /// Root height at which the zero pose stands with its lowest point on the floor
    /// (0.8814 m for the embedded model; DeepMimic states 0.8819 m).
    pub fn standing_root_height(&self) -> f64 {
        let mut data = self.new_data();
        self.set_zero_pose(&mut data, 0.0, 0.0, 0.0);
        data.kinematics();
        -self.lowest_point(&data)
    }

    /// The bodies that touch the floor in the contacts of `data` (valid after `step` or
    /// `forward`), each once, in contact order.
    pub fn ground_contact_bodies<M: ModelType>(&self, data: &MjData<M>) -> Vec<BodyId> {
        let mut bodies = Vec::new();
        for body in self.ground_contact_body_iter(data) {
            if !bodies.contains(&body) {
                bodies.push(body);
            }
        }
        bodies
    }

    /// The body of each floor contact in `data`, in contact order (a body once per contact).
    pub fn ground_contact_body_iter<'a, M: ModelType>(
        &'a self,
        data: &'a MjData<M>,
    ) -> impl Iterator<Item = BodyId> + 'a {
        let geom_body = self.model.geom_bodyid();
        let floor = self.floor as i32;
        data.contact().iter().filter_map(move |contact| {
            let other = if contact.geom[0] == floor {
                contact.geom[1]
            } else if contact.geom[1] == floor {
                contact.geom[0]
            } else {
                return None;
            };
            (other >= 0).then(|| geom_body[other as usize] as usize)
        })
    }

    /// Whether any body other than the two feet touches the floor (the environment's rule for
    /// locomotion, `FallContact::NonFoot`). Valid after `step` or `forward`. Allocation-free.
    pub fn non_foot_ground_contact<M: ModelType>(&self, data: &MjData<M>) -> bool {
        self.ground_contact_body_iter(data)
            .any(|body| !self.feet.contains(&body))
    }

    /// Writes each body's lowest point (world height of its geoms' lowest point, `inf` for a
    /// body without geoms) into `out`, indexed by body id, at the positions in `data`.
    pub fn body_bottoms<M: ModelType>(&self, data: &MjData<M>, out: &mut [f64]) {
        out.fill(f64::INFINITY);
        let geom_body = self.model.geom_bodyid();
        for geom in (0..self.model.ngeom() as usize).filter(|&geom| geom != self.floor) {
            let body = geom_body[geom] as usize;
            if let Some(slot) = out.get_mut(body) {
                *slot = slot.min(self.geom_bottom(data, geom));
            }
        }
    }
}
