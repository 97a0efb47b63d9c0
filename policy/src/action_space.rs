//! What a bundle's network predicts (`policy.json` `action_space`, format_version 2) and the
//! step limit the runtime enforces on the commanded step (docs/FORMATS.md, policy bundle).

/// How the rows of the predicted chunk relate to the robot's pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionKind {
    /// Each row is an absolute TCP pose `[x, y, z, qx, qy, qz, qw, gripper]` (8 values).
    Absolute,
    /// Each row is `[dx, dy, dz, rx, ry, rz, gripper]` (7 values): a position increment and a
    /// rotation vector (axis × angle, base frame, left-multiplied), plus the absolute gripper.
    /// `chained`: row 0 is relative to the observed TCP, row j > 0 to row j − 1's composed pose
    /// (`reference: "chained"`); otherwise every row is relative to the observed TCP
    /// (`reference: "observed"`).
    Relative { chained: bool },
}

impl ActionKind {
    /// The `action_space.kind` value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Absolute => "absolute",
            Self::Relative { .. } => "relative",
        }
    }

    /// Values per row of the network's chunk (`dims.action`).
    pub fn dim(self) -> usize {
        match self {
            Self::Absolute => sadp_core::ACTION_DIM,
            Self::Relative { .. } => RELATIVE_ACTION_DIM,
        }
    }

    /// The `action_space.names` of this kind, in order.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            Self::Absolute => &["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"],
            Self::Relative { .. } => &["dx", "dy", "dz", "rx", "ry", "rz", "gripper"],
        }
    }
}

/// Values per row of a relative chunk: dx, dy, dz, rx, ry, rz, gripper.
pub const RELATIVE_ACTION_DIM: usize = 7;

/// The action space of a bundle and its step limit. The commanded step (row 0 of the composed
/// chunk against the observed TCP) is at most `step_limit_factor × max_step_m` long and turns by
/// at most `step_limit_factor × max_rotation_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct ActionSpace {
    pub kind: ActionKind,
    /// The largest row-0 position step in the training demonstrations (m).
    pub max_step_m: f64,
    /// The largest row-0 rotation in the training demonstrations (rad).
    pub max_rotation_rad: f64,
    /// The runtime clamps the commanded step to this multiple of the maxima.
    pub step_limit_factor: f64,
}

impl ActionSpace {
    /// The position maximum assumed for a format_version 1 bundle (no maximum recorded).
    pub const V1_MAX_STEP_M: f64 = 0.024;
    /// The rotation maximum assumed for a format_version 1 bundle.
    pub const V1_MAX_ROTATION_RAD: f64 = 0.05;
    /// The default `step_limit_factor` (+50 %).
    pub const DEFAULT_STEP_LIMIT_FACTOR: f64 = 1.5;

    /// An action space with explicit maxima.
    pub fn new(
        kind: ActionKind,
        max_step_m: f64,
        max_rotation_rad: f64,
        step_limit_factor: f64,
    ) -> Self {
        Self {
            kind,
            max_step_m,
            max_rotation_rad,
            step_limit_factor,
        }
    }

    /// What a format_version 1 bundle predicts: absolute poses, with the documented default
    /// maxima (0.024 m, 0.05 rad) and factor 1.5.
    pub fn v1_default() -> Self {
        Self::new(
            ActionKind::Absolute,
            Self::V1_MAX_STEP_M,
            Self::V1_MAX_ROTATION_RAD,
            Self::DEFAULT_STEP_LIMIT_FACTOR,
        )
    }

    /// The longest commanded position step (m).
    pub fn step_limit_m(&self) -> f64 {
        self.step_limit_factor * self.max_step_m
    }

    /// The largest commanded rotation (rad).
    pub fn rotation_limit_rad(&self) -> f64 {
        self.step_limit_factor * self.max_rotation_rad
    }

    /// Values per row of the network's chunk.
    pub fn dim(&self) -> usize {
        self.kind.dim()
    }
}

impl Default for ActionSpace {
    fn default() -> Self {
        Self::v1_default()
    }
}
