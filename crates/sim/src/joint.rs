//! The DeepMimic joints of humanoid3d that have degrees of freedom (all but root and wrists).

/// How a DeepMimic joint is modelled in MuJoCo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// A DeepMimic spherical joint (a quaternion in the clips): three hinges `_x`, `_y`, `_z`.
    Spherical,
    /// A DeepMimic revolute joint (an angle about its +Z in the clips): one hinge about
    /// MuJoCo `(0, −1, 0)` with the same angle.
    Revolute,
}

/// A DeepMimic joint that moves (the root is a free joint, the wrists are fixed).
///
/// [`Joint::ALL`] lists them in the order of DeepMimic's clip frames, which is not MuJoCo's
/// `qpos` order (MuJoCo orders by the body tree: chest, neck, arms, then legs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Joint {
    /// Chest (spherical), child of the root.
    Chest,
    /// Neck (spherical), child of the chest; its body carries the head.
    Neck,
    /// Right hip (spherical).
    RightHip,
    /// Right knee (revolute).
    RightKnee,
    /// Right ankle (spherical); its body is the right foot.
    RightAnkle,
    /// Right shoulder (spherical).
    RightShoulder,
    /// Right elbow (revolute).
    RightElbow,
    /// Left hip (spherical).
    LeftHip,
    /// Left knee (revolute).
    LeftKnee,
    /// Left ankle (spherical); its body is the left foot.
    LeftAnkle,
    /// Left shoulder (spherical).
    LeftShoulder,
    /// Left elbow (revolute).
    LeftElbow,
}

impl Joint {
    /// All joints in DeepMimic's clip order (after the root): chest, neck, right hip, right
    /// knee, right ankle, right shoulder, right elbow, then the same for the left side.
    pub const ALL: [Joint; 12] = [
        Joint::Chest,
        Joint::Neck,
        Joint::RightHip,
        Joint::RightKnee,
        Joint::RightAnkle,
        Joint::RightShoulder,
        Joint::RightElbow,
        Joint::LeftHip,
        Joint::LeftKnee,
        Joint::LeftAnkle,
        Joint::LeftShoulder,
        Joint::LeftElbow,
    ];

    /// DeepMimic's name of the joint, which is also the MuJoCo body name (and, for revolute
    /// joints, the hinge and actuator name; spherical ones add `_x`, `_y`, `_z`).
    pub fn name(self) -> &'static str {
        match self {
            Joint::Chest => "chest",
            Joint::Neck => "neck",
            Joint::RightHip => "right_hip",
            Joint::RightKnee => "right_knee",
            Joint::RightAnkle => "right_ankle",
            Joint::RightShoulder => "right_shoulder",
            Joint::RightElbow => "right_elbow",
            Joint::LeftHip => "left_hip",
            Joint::LeftKnee => "left_knee",
            Joint::LeftAnkle => "left_ankle",
            Joint::LeftShoulder => "left_shoulder",
            Joint::LeftElbow => "left_elbow",
        }
    }

    /// Spherical or revolute.
    pub fn kind(self) -> JointKind {
        match self {
            Joint::RightKnee | Joint::RightElbow | Joint::LeftKnee | Joint::LeftElbow => {
                JointKind::Revolute
            }
            _ => JointKind::Spherical,
        }
    }

    /// Degrees of freedom (hinges) of the joint: 3 or 1.
    pub fn dof(self) -> usize {
        match self.kind() {
            JointKind::Spherical => 3,
            JointKind::Revolute => 1,
        }
    }

    /// Names of the MuJoCo hinges (and actuators) of this joint, in `qpos` order.
    pub fn hinge_names(self) -> Vec<String> {
        match self.kind() {
            JointKind::Spherical => ["x", "y", "z"]
                .iter()
                .map(|axis| format!("{}_{axis}", self.name()))
                .collect(),
            JointKind::Revolute => vec![self.name().to_string()],
        }
    }

    /// DeepMimic's PD gains and torque limit for this joint
    /// (`controllers/humanoid3d_ctrl.txt` and the character file): `(Kp, Kd, TorqueLim)`.
    pub fn deepmimic_pd(self) -> (f64, f64, f64) {
        match self {
            Joint::Chest => (1000.0, 100.0, 200.0),
            Joint::Neck => (100.0, 10.0, 50.0),
            Joint::RightHip | Joint::LeftHip => (500.0, 50.0, 200.0),
            Joint::RightKnee | Joint::LeftKnee => (500.0, 50.0, 150.0),
            Joint::RightAnkle | Joint::LeftAnkle => (400.0, 40.0, 90.0),
            Joint::RightShoulder | Joint::LeftShoulder => (400.0, 40.0, 100.0),
            Joint::RightElbow | Joint::LeftElbow => (300.0, 30.0, 60.0),
        }
    }

    /// The joint with this DeepMimic name, if any.
    pub fn from_name(name: &str) -> Option<Joint> {
        Joint::ALL.into_iter().find(|joint| joint.name() == name)
    }
}

impl std::fmt::Display for Joint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
