//! `policy.json` (DESIGN.md §4.6): parsed leniently about where a field sits (top level, `dims`
//! or `model`), strictly about its value, and checked against the robot and the text encoder.
//! Every refusal names the field.

use std::path::Path;

use serde_json::Value;

use crate::ddim::DdimConfig;
use crate::normaliser::MinMax;
use crate::{ActionKind, ActionSpace, PolicyError, Variant};

/// What the robot needs from a bundle: its kind, vector sizes and what its gripper reports.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct RobotSpec {
    /// `sim`, `ur5e`, …
    pub kind: String,
    pub proprio_dim: usize,
    pub action_dim: usize,
    /// The robot's gripper feedback (`position` or `command`; `sadp_robot::GripperFeedback`).
    pub gripper: String,
}

impl RobotSpec {
    /// The simulator and the UR5e share one layout: proprio 20 (DESIGN §4.1), action 8; the
    /// gripper reports its position (see [`RobotSpec::with_gripper`]).
    pub fn new(kind: &str) -> Self {
        Self {
            kind: kind.to_string(),
            proprio_dim: sadp_core::PROPRIO_DIM,
            action_dim: sadp_core::ACTION_DIM,
            gripper: GRIPPER_POSITION.to_string(),
        }
    }

    /// The robot's gripper reports `gripper` (`position` or `command`).
    pub fn with_gripper(mut self, gripper: &str) -> Self {
        self.gripper = gripper.to_string();
        self
    }
}

/// The gripper feedback of bundles that do not record one: the simulator's fingers.
const GRIPPER_POSITION: &str = "position";

/// The observation contract a bundle was trained with (`observation` in policy.json; DESIGN.md
/// §4.1, FORMATS.md "The observation contract").
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct ObservationSpec {
    /// The proprio contract (`observation.proprio`): `sadp-proprio-1`.
    pub proprio: String,
    /// What the gripper opening meant in its data (`observation.gripper`): `position` or
    /// `command`.
    pub gripper: String,
    /// Whether policy.json records it; bundles trained before 2026-12-22 do not, and were all
    /// trained on the simulator, whose observations are `sadp-proprio-1` with `position`.
    pub recorded: bool,
}

impl Default for ObservationSpec {
    fn default() -> Self {
        Self {
            proprio: sadp_core::PROPRIO_CONTRACT.to_string(),
            gripper: GRIPPER_POSITION.to_string(),
            recorded: false,
        }
    }
}

/// The text encoder a bundle was trained with (must equal the one the runtime uses).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct EncoderSpec {
    pub id: String,
    pub dim: usize,
}

impl EncoderSpec {
    /// An encoder spec from its id and embedding dimension.
    pub fn new(id: &str, dim: usize) -> Self {
        Self {
            id: id.to_string(),
            dim,
        }
    }
}

/// The parsed, validated `policy.json`.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Manifest {
    pub format_version: u64,
    pub id: Option<String>,
    pub variant: Variant,
    pub robot_kind: Option<String>,
    pub n_obs: usize,
    pub horizon: usize,
    pub n_points: usize,
    pub proprio_dim: usize,
    /// Values per row of the network's chunk (`dims.action`): 8 absolute, 7 relative.
    pub action_dim: usize,
    /// What the network predicts and the step limit (format_version 1: absolute, defaults).
    pub action_space: ActionSpace,
    pub max_subgoals: usize,
    pub text_encoder: EncoderSpec,
    pub points: MinMax,
    pub proprio: MinMax,
    pub action: MinMax,
    pub scheduler: DdimConfig,
    pub alphas_cumprod: Option<Vec<f32>>,
    pub timesteps: Option<Vec<i64>>,
    pub tau: f32,
    /// Expected encoder inputs, in order, if `policy.json` names them (`graphs.encoder.inputs`).
    pub encoder_inputs: Option<Vec<String>>,
    /// The denoiser's weights (`graphs.denoiser.precision`, format 3): `fp32` or `int8`.
    pub denoiser_precision: String,
    /// The objects whose points the bundle was trained on, per task (`observes`; absent in
    /// bundles trained before 2026-12-21).
    pub observes: Option<Observes>,
    /// The scene seeds its training episodes were recorded on, per task
    /// (`provenance.data_report.scenes`; absent in bundles trained before 2026-12-21 noon).
    pub trained_scenes: Option<TrainedScenes>,
    /// The observation contract it was trained with (`observation`).
    pub observation: ObservationSpec,
}

/// `observes`: task name → the plan objects whose points its demonstrations recorded.
pub type Observes = std::collections::BTreeMap<String, Vec<String>>;

/// `provenance.data_report.scenes`: task name → the scene seeds of the episodes it trained on, as
/// inclusive ranges `(first, last)`.
pub type TrainedScenes = std::collections::BTreeMap<String, Vec<(u64, u64)>>;

/// The ranges of `task` in `scenes` (empty: no episode of that task); None when the bundle does
/// not say.
pub(crate) fn scenes_of<'a>(
    scenes: Option<&'a TrainedScenes>,
    task: &str,
) -> Option<&'a [(u64, u64)]> {
    Some(scenes?.get(task).map_or(&[], Vec::as_slice))
}

/// The objects whose points the bundle is given for a plan of `objects` whose subgoals act on
/// `targets`: of the tasks' observed objects that all lie among the plan's and hold every
/// subgoal's target, the largest (the plan's own when a task observed exactly those, in any
/// order; a PutItemInDrawer bundle trained without the cabinet gets the plan's minus the
/// cabinet), in plan order. The refusal in one line otherwise.
pub(crate) fn observed_objects(
    observes: &Observes,
    bundle: &str,
    objects: &[String],
    targets: &[String],
) -> Result<Vec<String>, String> {
    let fits = |o: &&Vec<String>| {
        o.iter().all(|x| objects.contains(x))
            && targets
                .iter()
                .all(|t| o.contains(t) || !objects.contains(t))
    };
    // The first of the largest: `max_by_key` would keep the last.
    let part =
        observes
            .values()
            .filter(fits)
            .fold(None, |best: Option<&Vec<String>>, o| match best {
                Some(b) if b.len() >= o.len() => Some(b),
                _ => Some(o),
            });
    if let Some(part) = part {
        return Ok(objects
            .iter()
            .filter(|x| part.contains(x))
            .cloned()
            .collect());
    }
    let seen: Vec<String> = observes
        .iter()
        .map(|(task, o)| format!("{task}: {}", o.join(", ")))
        .collect();
    Err(format!(
        "bundle {bundle} was trained observing {}, but this plan's objects are {}: its target \
         points would not be what it learned from; retrain it on demonstrations of this plan \
         (docs/FORMATS.md, \"Which bundle runs\")",
        seen.join("; "),
        objects.join(", ")
    ))
}

struct Doc<'a> {
    file: &'a Path,
    root: Value,
}

impl Doc<'_> {
    fn err(&self, field: &str, reason: impl Into<String>) -> PolicyError {
        PolicyError::field(self.file, field, reason)
    }

    /// The first of `paths` (dot-separated) that exists.
    fn find<P: AsRef<str>>(&self, paths: &[P]) -> Option<&Value> {
        paths.iter().find_map(|p| {
            p.as_ref()
                .split('.')
                .try_fold(&self.root, |v, key| v.get(key))
                .filter(|v| !v.is_null())
        })
    }

    fn usize<P: AsRef<str>>(
        &self,
        field: &str,
        paths: &[P],
        default: Option<usize>,
    ) -> Result<usize, PolicyError> {
        match self.find(paths) {
            Some(v) => v.as_u64().map(|x| x as usize).ok_or_else(|| {
                self.err(field, format!("expected a non-negative integer, got {v}"))
            }),
            None => default.ok_or_else(|| self.err(field, "missing")),
        }
    }

    fn string<P: AsRef<str>>(
        &self,
        field: &str,
        paths: &[P],
    ) -> Result<Option<String>, PolicyError> {
        match self.find(paths) {
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(self.err(field, format!("expected a string, got {v}"))),
            None => Ok(None),
        }
    }

    /// A finite number at least `min` (`min_exclusive`: greater than `min`).
    fn number(
        &self,
        field: &str,
        default: Option<f64>,
        min: f64,
        min_exclusive: bool,
    ) -> Result<f64, PolicyError> {
        let Some(v) = self.find(&[field]) else {
            return default.ok_or_else(|| self.err(field, "missing"));
        };
        let bound = if min_exclusive {
            "greater than"
        } else {
            "at least"
        };
        v.as_f64()
            .filter(|x| x.is_finite() && (*x > min || (!min_exclusive && *x == min)))
            .ok_or_else(|| self.err(field, format!("expected a number {bound} {min}, got {v}")))
    }

    fn bool<P: AsRef<str>>(
        &self,
        field: &str,
        paths: &[P],
        default: bool,
    ) -> Result<bool, PolicyError> {
        match self.find(paths) {
            Some(Value::Bool(b)) => Ok(*b),
            Some(v) => Err(self.err(field, format!("expected true or false, got {v}"))),
            None => Ok(default),
        }
    }

    fn minmax<P: AsRef<str>>(
        &self,
        field: &str,
        paths: &[P],
        dim: usize,
    ) -> Result<MinMax, PolicyError> {
        let v = self.find(paths).ok_or_else(|| self.err(field, "missing"))?;
        let mm: MinMax = serde_json::from_value(v.clone()).map_err(|e| {
            self.err(
                field,
                format!("expected {{\"min\": [..], \"max\": [..]}}: {e}"),
            )
        })?;
        mm.check(dim).map_err(|r| self.err(field, r))?;
        Ok(mm)
    }
}

impl Manifest {
    /// The newest `format_version` this runtime reads. Format 3 hoists the denoiser's FiLM:
    /// `encoder.onnx` also outputs `film_cond`, `film_step.onnx` maps timesteps to their part
    /// (run once at load), and `denoiser.onnx` takes `(sample, film)`.
    pub const FORMAT_VERSION: u64 = 3;

    /// Whether the denoiser takes FiLM inputs (format 3) rather than `(timestep, cond)`.
    pub fn hoisted_film(&self) -> bool {
        self.format_version >= 3
    }

    /// Reads and parses `path` (a `policy.json`).
    pub fn read(path: &Path) -> Result<Self, PolicyError> {
        let text = std::fs::read_to_string(path).map_err(|e| PolicyError::File {
            path: path.to_path_buf(),
            reason: if e.kind() == std::io::ErrorKind::NotFound {
                "missing (a policy bundle needs policy.json, encoder.onnx, denoiser.onnx)".into()
            } else {
                e.to_string()
            },
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a `policy.json` (`file` names it in errors).
    pub fn parse(text: &str, file: &Path) -> Result<Self, PolicyError> {
        let root: Value = serde_json::from_str(text)
            .map_err(|e| PolicyError::field(file, "(json)", e.to_string()))?;
        let d = Doc { file, root };
        let format_version = d.usize("format_version", &["format_version", "format"], None)? as u64;
        if !(1..=Self::FORMAT_VERSION).contains(&format_version) {
            return Err(d.err(
                "format_version",
                format!(
                    "{format_version} is not supported (expected 1, 2 or {}; a newer bundle needs a newer sadp-tui)",
                    Self::FORMAT_VERSION
                ),
            ));
        }
        let variant_s = d
            .string("variant", &["variant", "model.variant"])?
            .ok_or_else(|| d.err("variant", "missing"))?;
        let variant = Variant::parse(&variant_s).ok_or_else(|| {
            d.err(
                "variant",
                format!("{variant_s:?} is not one of {}", Variant::NAMES.join(", ")),
            )
        })?;
        let proprio_dim = d.usize(
            "dims.proprio",
            &["dims.proprio", "network.proprio_dim", "proprio_dim"],
            None,
        )?;
        let action_dim = d.usize(
            "dims.action",
            &["dims.action", "network.action_dim", "action_dim"],
            None,
        )?;
        let n_obs = d.usize(
            "horizons.n_obs",
            &["horizons.n_obs", "network.n_obs", "n_obs"],
            Some(2),
        )?;
        let horizon = d.usize(
            "horizons.horizon",
            &["horizons.horizon", "network.horizon", "horizon"],
            None,
        )?;
        let n_points = d.usize(
            "dims.points",
            &["dims.points", "network.n_points", "n_points"],
            Some(512),
        )?;
        let max_subgoals = d.usize(
            "dims.max_subgoals",
            &["dims.max_subgoals", "network.max_subgoals", "max_subgoals"],
            Some(32),
        )?;
        if let Some(n_act) = d.find(&["horizons.n_act"])
            && n_act.as_u64() != Some(1)
        {
            return Err(d.err(
                "horizons.n_act",
                format!("{n_act} is not supported (the runtime executes 1 action per step)"),
            ));
        }
        if let Some(pd) = d.find(&["dims.point_dim"])
            && pd.as_u64() != Some(3)
        {
            return Err(d.err("dims.point_dim", format!("{pd}: points must be xyz (3)")));
        }
        for (name, v) in [
            ("n_obs", n_obs),
            ("horizon", horizon),
            ("n_points", n_points),
            ("dims.action", action_dim),
            ("dims.proprio", proprio_dim),
        ] {
            if v == 0 {
                return Err(d.err(name, "must be at least 1"));
            }
        }
        let te_id = d
            .string("text_encoder.id", &["text_encoder.id", "text_encoder_id"])?
            .ok_or_else(|| d.err("text_encoder.id", "missing"))?;
        let te_dim = d.usize(
            "text_encoder.dim",
            &[
                "text_encoder.dim",
                "text_dim",
                "dims.text_dim",
                "model.text_dim",
            ],
            None,
        )?;
        let norm = |q: &str| {
            [
                format!("normaliser.{q}"),
                format!("normalizer.{q}"),
                format!("normalisation.{q}"),
            ]
        };
        let action_space = action_space(&d, format_version)?;
        if action_dim != action_space.dim() {
            return Err(d.err(
                "dims.action",
                format!(
                    "expected {} for {} actions{}, found {action_dim}",
                    action_space.dim(),
                    action_space.kind.name(),
                    if format_version == 1 {
                        " (format_version 1)"
                    } else {
                        ""
                    },
                ),
            ));
        }
        let points = d.minmax("normaliser.points", &norm("points"), 3)?;
        let proprio = d.minmax("normaliser.proprio", &norm("proprio"), proprio_dim)?;
        let action = d.minmax("normaliser.action", &norm("action"), action_dim)?;

        let mut timesteps = None;
        if let Some(kind) = d.string("scheduler.kind", &["scheduler.kind"])?
            && !kind.eq_ignore_ascii_case("ddim")
        {
            return Err(d.err(
                "scheduler.kind",
                format!("{kind:?}: only \"ddim\" is supported"),
            ));
        }
        for (field, want) in [
            ("beta_schedule", "squaredcos_cap_v2"),
            ("prediction_type", "epsilon"),
            ("timestep_spacing", "leading"),
        ] {
            let path = format!("scheduler.{field}");
            if let Some(v) = d.string(&path, &[&path])?
                && v != want
            {
                return Err(d.err(&path, format!("{v:?} is not supported (expected {want:?})")));
            }
        }
        if let Some(off) = d.find(&["scheduler.steps_offset"])
            && off.as_u64() != Some(0)
        {
            return Err(d.err(
                "scheduler.steps_offset",
                format!("{off} is not supported (expected 0)"),
            ));
        }
        if let Some(ts) = d.find(&["scheduler.timesteps"]) {
            let ts: Vec<i64> = serde_json::from_value(ts.clone())
                .map_err(|e| d.err("scheduler.timesteps", e.to_string()))?;
            timesteps = Some(ts);
        }
        if let Some(eta) = d.find(&["scheduler.eta"])
            && eta.as_f64() != Some(0.0)
        {
            return Err(d.err(
                "scheduler.eta",
                format!("{eta} is not supported (expected 0)"),
            ));
        }
        let scheduler = DdimConfig {
            num_train_timesteps: d.usize(
                "scheduler.num_train_timesteps",
                &["scheduler.num_train_timesteps"],
                Some(100),
            )?,
            num_inference_steps: d.usize(
                "scheduler.num_inference_steps",
                &["scheduler.num_inference_steps"],
                Some(10),
            )?,
            clip_sample: d.bool("scheduler.clip_sample", &["scheduler.clip_sample"], true)?,
            clip_sample_range: d
                .find(&["scheduler.clip_sample_range"])
                .and_then(Value::as_f64)
                .unwrap_or(1.0) as f32,
            set_alpha_to_one: d.bool(
                "scheduler.set_alpha_to_one",
                &["scheduler.set_alpha_to_one"],
                true,
            )?,
        };
        let alphas_cumprod = match d.find(&["scheduler.alphas_cumprod"]) {
            Some(v) => Some(
                serde_json::from_value::<Vec<f32>>(v.clone())
                    .map_err(|e| d.err("scheduler.alphas_cumprod", e.to_string()))?,
            ),
            None => None,
        };
        let tau = match d.find(&["tau", "switching.tau"]) {
            Some(v) => v
                .as_f64()
                .filter(|t| (0.0..=1.0).contains(t))
                .ok_or_else(|| d.err("tau", format!("{v} must be a number in [0, 1]")))?
                as f32,
            None => 0.2,
        };
        let denoiser_precision = d
            .string("graphs.denoiser.precision", &["graphs.denoiser.precision"])?
            .unwrap_or_else(|| "fp32".to_string());
        if !matches!(denoiser_precision.as_str(), "fp32" | "int8") {
            return Err(d.err(
                "graphs.denoiser.precision",
                format!("{denoiser_precision:?} is not one of \"fp32\", \"int8\""),
            ));
        }
        Ok(Self {
            format_version,
            denoiser_precision,
            id: d.string("id", &["id", "name"])?,
            variant,
            robot_kind: d
                .string("robot_kind", &["robot_kind", "robot.kind", "robot"])
                .ok()
                .flatten(),
            n_obs,
            horizon,
            n_points,
            proprio_dim,
            action_dim,
            action_space,
            max_subgoals,
            text_encoder: EncoderSpec {
                id: te_id,
                dim: te_dim,
            },
            points,
            proprio,
            action,
            scheduler,
            alphas_cumprod,
            timesteps,
            tau,
            encoder_inputs: match d.find(&["graphs.encoder.inputs"]) {
                Some(v) => Some(
                    serde_json::from_value(v.clone())
                        .map_err(|e| d.err("graphs.encoder.inputs", e.to_string()))?,
                ),
                None => None,
            },
            observes: match d.find(&["observes"]) {
                Some(v) => Some(serde_json::from_value(v.clone()).map_err(|e| {
                    d.err("observes", format!("expected {{task: [object, …]}}: {e}"))
                })?),
                None => None,
            },
            observation: match d.find(&["observation"]) {
                None => ObservationSpec::default(),
                Some(v) => {
                    let field = |name: &str| -> Result<String, PolicyError> {
                        v.get(name)
                            .and_then(Value::as_str)
                            .map(str::to_owned)
                            .ok_or_else(|| {
                                d.err(&format!("observation.{name}"), "missing or not a string")
                            })
                    };
                    let spec = ObservationSpec {
                        proprio: field("proprio")?,
                        gripper: field("gripper")?,
                        recorded: true,
                    };
                    if spec.proprio != sadp_core::PROPRIO_CONTRACT {
                        return Err(d.err(
                            "observation.proprio",
                            format!(
                                "{:?} is not the contract this build observes ({:?})",
                                spec.proprio,
                                sadp_core::PROPRIO_CONTRACT
                            ),
                        ));
                    }
                    if !matches!(spec.gripper.as_str(), "position" | "command") {
                        return Err(d.err(
                            "observation.gripper",
                            format!("{:?} is not \"position\" or \"command\"", spec.gripper),
                        ));
                    }
                    spec
                }
            },
            trained_scenes: match d.find(&["provenance.data_report.scenes"]) {
                Some(v) => Some(
                    serde_json::from_value::<TrainedScenes>(v.clone())
                        .ok()
                        .filter(|m| m.values().flatten().all(|(a, b)| a <= b))
                        .ok_or_else(|| {
                            d.err(
                                "provenance.data_report.scenes",
                                "must map each task to [[first, last], …] scene seed ranges",
                            )
                        })?,
                ),
                None => None,
            },
        })
    }

    /// Refuses a bundle that does not fit `robot` or `encoder`, naming the field.
    pub fn check_against(
        &self,
        file: &Path,
        robot: &RobotSpec,
        encoder: Option<&EncoderSpec>,
    ) -> Result<(), PolicyError> {
        let err = |field: &str, reason: String| PolicyError::field(file, field, reason);
        if self.proprio_dim != robot.proprio_dim {
            return Err(err(
                "dims.proprio",
                format!(
                    "bundle has {}, robot {} has {}",
                    self.proprio_dim, robot.kind, robot.proprio_dim
                ),
            ));
        }
        // Both kinds compose to the robot's absolute 8-value action.
        if robot.action_dim != sadp_core::ACTION_DIM {
            return Err(err(
                "dims.action",
                format!(
                    "bundle composes {}-value actions, robot {} has {}",
                    sadp_core::ACTION_DIM,
                    robot.kind,
                    robot.action_dim
                ),
            ));
        }
        if let Some(kind) = &self.robot_kind
            && !kind.is_empty()
            && kind != &robot.kind
            && !(is_ur_family(kind) && is_ur_family(&robot.kind))
        {
            return Err(err(
                "robot_kind",
                format!("bundle was trained for {kind:?}, robot is {:?}", robot.kind),
            ));
        }
        if self.observation.gripper != robot.gripper {
            let how = if robot.gripper == "command" {
                " (a Robotiq gripper with position feedback: SADP_UR_GRIPPER=robotiq)"
            } else {
                ""
            };
            return Err(err(
                "observation.gripper",
                format!(
                    "bundle was trained on gripper feedback {:?}, robot {}'s gripper reports {:?}{how}",
                    self.observation.gripper, robot.kind, robot.gripper
                ),
            ));
        }
        if let Some(enc) = encoder {
            if self.text_encoder.dim != enc.dim {
                return Err(err(
                    "text_encoder.dim",
                    format!(
                        "bundle has {}, text encoder {} has {}",
                        self.text_encoder.dim, enc.id, enc.dim
                    ),
                ));
            }
            if self.text_encoder.id != enc.id {
                return Err(err(
                    "text_encoder.id",
                    format!(
                        "bundle has {:?}, text encoder is {:?}",
                        self.text_encoder.id, enc.id
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The `action_space` block (format_version 2); format_version 1 bundles predict absolute poses
/// and get the documented default maxima.
fn action_space(d: &Doc<'_>, format_version: u64) -> Result<ActionSpace, PolicyError> {
    let block = d.find(&["action_space"]);
    if format_version == 1 {
        return match block {
            Some(_) => Err(d.err(
                "action_space",
                "format_version 1 bundles have none (set format_version 2)",
            )),
            None => Ok(ActionSpace::v1_default()),
        };
    }
    match block {
        Some(v) if v.is_object() => {}
        Some(v) => return Err(d.err("action_space", format!("expected an object, got {v}"))),
        None => {
            return Err(d.err(
                "action_space",
                "missing (format_version 2 declares what the network predicts)",
            ));
        }
    }
    let kind_s = d
        .string("action_space.kind", &["action_space.kind"])?
        .ok_or_else(|| d.err("action_space.kind", "missing"))?;
    let kind = match kind_s.as_str() {
        "absolute" => ActionKind::Absolute,
        "relative" => {
            let rotation = d
                .string("action_space.rotation", &["action_space.rotation"])?
                .ok_or_else(|| d.err("action_space.rotation", "missing (\"rotvec_base\")"))?;
            if rotation != "rotvec_base" {
                return Err(d.err(
                    "action_space.rotation",
                    format!("{rotation:?} is not supported (expected \"rotvec_base\")"),
                ));
            }
            let reference = d
                .string("action_space.reference", &["action_space.reference"])?
                .ok_or_else(|| d.err("action_space.reference", "missing (\"chained\")"))?;
            let chained = match reference.as_str() {
                "chained" => true,
                "observed" => false,
                other => {
                    return Err(d.err(
                        "action_space.reference",
                        format!("{other:?} is not one of \"chained\", \"observed\""),
                    ));
                }
            };
            ActionKind::Relative { chained }
        }
        other => {
            return Err(d.err(
                "action_space.kind",
                format!("{other:?} is not one of \"absolute\", \"relative\""),
            ));
        }
    };
    if let Some(names) = d.find(&["action_space.names"]) {
        let want = kind.names();
        let ok = names.as_array().is_some_and(|a| {
            a.len() == want.len() && a.iter().zip(want).all(|(n, w)| n.as_str() == Some(*w))
        });
        if !ok {
            return Err(d.err(
                "action_space.names",
                format!(
                    "{names} do not fit {} actions (expected {want:?})",
                    kind.name()
                ),
            ));
        }
    }
    Ok(ActionSpace::new(
        kind,
        d.number("action_space.max_step_m", None, 0.0, true)?,
        d.number("action_space.max_rotation_rad", None, 0.0, false)?,
        d.number(
            "action_space.step_limit_factor",
            Some(ActionSpace::DEFAULT_STEP_LIMIT_FACTOR),
            0.0,
            true,
        )?,
    ))
}

/// The simulator emulates the UR5e's state layout, so a bundle of either kind runs on both.
fn is_ur_family(kind: &str) -> bool {
    matches!(kind, "sim" | "ur5e")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// A minimal valid `policy.json` of `format_version` with `action_dim` values per row.
    fn doc(format_version: u64, action_dim: usize) -> Value {
        json!({
            "format_version": format_version,
            "variant": "sadp",
            "dims": {"proprio": 20, "action": action_dim},
            "horizons": {"horizon": 4},
            "text_encoder": {"id": "x", "dim": 8},
            "normaliser": {
                "points": {"min": vec![-1.0; 3], "max": vec![1.0; 3]},
                "proprio": {"min": vec![-1.0; 20], "max": vec![1.0; 20]},
                "action": {"min": vec![-1.0; action_dim], "max": vec![1.0; action_dim]},
            },
        })
    }

    fn relative_block() -> Value {
        json!({
            "kind": "relative",
            "names": ["dx", "dy", "dz", "rx", "ry", "rz", "gripper"],
            "rotation": "rotvec_base",
            "reference": "chained",
            "max_step_m": 0.0241,
            "max_rotation_rad": 0.0012,
            "step_limit_factor": 1.5,
        })
    }

    fn parse(v: &Value) -> Result<Manifest, String> {
        Manifest::parse(&v.to_string(), Path::new("b/policy.json")).map_err(|e| e.to_string())
    }

    #[test]
    fn version_1_is_absolute_with_the_documented_defaults() {
        let m = parse(&doc(1, 8)).unwrap();
        assert_eq!(m.action_space, ActionSpace::v1_default());
        assert_eq!(m.action_space.kind, ActionKind::Absolute);
        assert!((m.action_space.step_limit_m() - 0.036).abs() < 1e-12);
        assert!((m.action_space.rotation_limit_rad() - 0.075).abs() < 1e-12);
        let mut v = doc(1, 8);
        v["action_space"] = relative_block();
        let err = parse(&v).unwrap_err();
        assert!(
            err.contains("`action_space`") && err.contains("format_version 2"),
            "{err}"
        );
    }

    #[test]
    fn version_2_reads_the_action_space() {
        let mut v = doc(2, 7);
        v["action_space"] = relative_block();
        let m = parse(&v).unwrap();
        assert_eq!(
            m.action_space,
            ActionSpace::new(ActionKind::Relative { chained: true }, 0.0241, 0.0012, 1.5)
        );
        v["action_space"]["reference"] = "observed".into();
        v["action_space"]
            .as_object_mut()
            .unwrap()
            .remove("step_limit_factor");
        let m = parse(&v).unwrap();
        assert_eq!(m.action_space.kind, ActionKind::Relative { chained: false });
        assert_eq!(m.action_space.step_limit_factor, 1.5, "default factor");
        let mut v = doc(2, 8);
        v["action_space"] = json!({
            "kind": "absolute",
            "names": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"],
            "max_step_m": 0.02, "max_rotation_rad": 0.0, "step_limit_factor": 2.0,
        });
        let m = parse(&v).unwrap();
        assert_eq!(
            m.action_space,
            ActionSpace::new(ActionKind::Absolute, 0.02, 0.0, 2.0)
        );
    }

    #[test]
    fn a_wrong_action_dimension_names_the_field_expected_and_found() {
        let mut v = doc(2, 8);
        v["action_space"] = relative_block();
        let err = parse(&v).unwrap_err();
        assert_eq!(
            err,
            "b/policy.json: field `dims.action`: expected 7 for relative actions, found 8"
        );
        let err = parse(&doc(1, 7)).unwrap_err();
        assert_eq!(
            err,
            "b/policy.json: field `dims.action`: expected 8 for absolute actions (format_version 1), found 7"
        );
    }

    #[test]
    fn bad_action_space_fields_are_named() {
        let cases: [(&str, Value, &str); 9] = [
            ("kind", json!("delta"), "action_space.kind"),
            ("rotation", json!("quat"), "action_space.rotation"),
            ("reference", json!("first"), "action_space.reference"),
            ("names", json!(["x"]), "action_space.names"),
            ("max_step_m", json!(0.0), "action_space.max_step_m"),
            ("max_step_m", json!("far"), "action_space.max_step_m"),
            (
                "max_rotation_rad",
                json!(-0.1),
                "action_space.max_rotation_rad",
            ),
            (
                "step_limit_factor",
                json!(0),
                "action_space.step_limit_factor",
            ),
            (
                "max_rotation_rad",
                Value::Null,
                "action_space.max_rotation_rad",
            ),
        ];
        for (key, value, field) in cases {
            let mut v = doc(2, 7);
            v["action_space"] = relative_block();
            v["action_space"][key] = value;
            let err = parse(&v).unwrap_err();
            assert!(err.contains(&format!("`{field}`")), "{key}: {err}");
            assert!(!err.contains('\n'));
        }
        let err = parse(&doc(2, 7)).unwrap_err();
        assert!(err.contains("`action_space`: missing"), "{err}");
        let err = parse(&doc(4, 8)).unwrap_err();
        assert!(
            err.contains("`format_version`") && err.contains("expected 1, 2 or 3"),
            "{err}"
        );
        let mut v = doc(3, 7);
        v["action_space"] = relative_block();
        let m = parse(&v).unwrap();
        assert!(m.hoisted_film() && m.denoiser_precision == "fp32");
        v["graphs"] = json!({"denoiser": {"precision": "int8"}});
        assert_eq!(parse(&v).unwrap().denoiser_precision, "int8");
        v["graphs"] = json!({"denoiser": {"precision": "bf16"}});
        let err = parse(&v).unwrap_err();
        assert!(err.contains("`graphs.denoiser.precision`"), "{err}");
        assert!(!parse(&doc(1, 8)).unwrap().hoisted_film());
    }

    #[test]
    fn observes_names_the_objects_each_task_was_trained_on() {
        let mut v = doc(3, 7);
        v["action_space"] = relative_block();
        assert!(
            parse(&v).unwrap().observes.is_none(),
            "older bundles do not say"
        );
        v["observes"] = json!({"close_drawer": ["drawer", "handle", "cabinet"]});
        let observes = parse(&v).unwrap().observes.unwrap();
        let objects = |o: &[&str]| o.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let targets = objects(&["handle", "drawer"]);
        // Any order of the same objects is the same observation.
        let plan = objects(&["cabinet", "drawer", "handle"]);
        assert_eq!(
            observed_objects(&observes, "b", &plan, &targets).unwrap(),
            plan
        );
        let err = observed_objects(&observes, "b", &objects(&["drawer", "handle"]), &targets)
            .unwrap_err();
        assert!(
            err.contains("bundle b was trained observing close_drawer: drawer, handle, cabinet")
                && err.contains("this plan's objects are drawer, handle")
                && !err.contains('\n'),
            "{err}"
        );
        // Trained without the cabinet: a plan that also names it runs on the objects the bundle
        // saw, in plan order, as long as every subgoal's target is one of them.
        v["observes"] = json!({"put_item_in_drawer": ["item", "drawer", "handle"]});
        let observes = parse(&v).unwrap().observes.unwrap();
        let plan = objects(&["item", "drawer", "handle", "cabinet"]);
        assert_eq!(
            observed_objects(
                &observes,
                "b",
                &plan,
                &objects(&["handle", "drawer", "item"])
            )
            .unwrap(),
            objects(&["item", "drawer", "handle"])
        );
        // A subgoal acting on an object it never saw is refused.
        let err =
            observed_objects(&observes, "b", &plan, &objects(&["item", "cabinet"])).unwrap_err();
        assert!(
            err.contains("this plan's objects are item, drawer, handle, cabinet"),
            "{err}"
        );
        v["observes"] = json!(["drawer"]);
        let err = parse(&v).unwrap_err();
        assert!(err.contains("observes"), "{err}");
    }

    #[test]
    fn trained_scenes_are_seed_ranges_per_task_and_a_malformed_record_is_refused() {
        let mut v = doc(3, 7);
        v["action_space"] = relative_block();
        assert!(
            parse(&v).unwrap().trained_scenes.is_none(),
            "older bundles do not say"
        );
        v["provenance"] = json!({"data_report": {"scenes": null}});
        assert!(
            parse(&v).unwrap().trained_scenes.is_none(),
            "a set without seeds"
        );
        v["provenance"]["data_report"]["scenes"] =
            json!({"open_drawer": [[0, 39], [100005, 100009]], "close_drawer": [[100000, 100019]]});
        let scenes = parse(&v).unwrap().trained_scenes;
        assert_eq!(
            scenes_of(scenes.as_ref(), "open_drawer"),
            Some(&[(0, 39), (100_005, 100_009)][..])
        );
        assert_eq!(
            scenes_of(scenes.as_ref(), "close_drawer"),
            Some(&[(100_000, 100_019)][..])
        );
        // A task it has no episodes of: none of its scenes; a bundle that does not say: None.
        assert_eq!(
            scenes_of(scenes.as_ref(), "slide_block_to_target"),
            Some(&[][..])
        );
        assert_eq!(scenes_of(None, "open_drawer"), None);
        for bad in [
            json!([1, 2]),
            json!({"open_drawer": [[5, 1]]}),
            json!({"open_drawer": [[0, "9"]]}),
            json!({"open_drawer": 3}),
        ] {
            v["provenance"]["data_report"]["scenes"] = bad.clone();
            let err = parse(&v).unwrap_err();
            assert!(
                err.ends_with(
                    "field `provenance.data_report.scenes`: must map each task to [[first, \
                     last], …] scene seed ranges"
                ),
                "{bad}: {err}"
            );
        }
    }

    #[test]
    fn the_observation_contract_is_recorded_checked_and_refused_on_another_gripper() {
        let file = Path::new("b/policy.json");
        let mut v = doc(3, 7);
        v["action_space"] = relative_block();
        // Not recorded: the simulator's contract, position feedback.
        let m = parse(&v).unwrap();
        assert_eq!(m.observation, ObservationSpec::default());
        assert!(!m.observation.recorded);
        let sim = RobotSpec::new("sim");
        m.check_against(file, &sim, None).unwrap();
        let digital = RobotSpec::new("ur5e").with_gripper("command");
        let err = m
            .check_against(file, &digital, None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`observation.gripper`")
                && err.contains("\"position\"")
                && err.contains("SADP_UR_GRIPPER=robotiq"),
            "{err}"
        );
        // Recorded: a command-only bundle runs on the digital gripper, not on the fingers.
        v["observation"] = json!({"proprio": "sadp-proprio-1", "gripper": "command"});
        let m = parse(&v).unwrap();
        assert!(m.observation.recorded);
        m.check_against(file, &digital, None).unwrap();
        let err = m.check_against(file, &sim, None).unwrap_err().to_string();
        assert!(err.contains("`observation.gripper`"), "{err}");
        for (bad, field) in [
            (
                json!({"proprio": "sadp-proprio-0", "gripper": "position"}),
                "observation.proprio",
            ),
            (
                json!({"proprio": "sadp-proprio-1", "gripper": "digital"}),
                "observation.gripper",
            ),
            (json!({"proprio": "sadp-proprio-1"}), "observation.gripper"),
        ] {
            v["observation"] = bad.clone();
            let err = parse(&v).unwrap_err();
            assert!(err.contains(&format!("`{field}`")), "{bad}: {err}");
        }
    }
}
