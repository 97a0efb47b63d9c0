//! `policy.json` (DESIGN.md §4.6): parsed leniently about where a field sits (top level, `dims`
//! or `model`), strictly about its value, and checked against the robot and the text encoder.
//! Every refusal names the field.

use std::path::Path;

use serde_json::Value;

use crate::ddim::DdimConfig;
use crate::normaliser::MinMax;
use crate::{PolicyError, Variant};

/// What the robot needs from a bundle: its kind and vector sizes.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct RobotSpec {
    /// `sim`, `ur5e`, …
    pub kind: String,
    pub proprio_dim: usize,
    pub action_dim: usize,
}

impl RobotSpec {
    /// The simulator and the UR5e share one layout: proprio 20 (DESIGN §4.1), action 8.
    pub fn new(kind: &str) -> Self {
        Self {
            kind: kind.to_string(),
            proprio_dim: sadp_core::PROPRIO_DIM,
            action_dim: sadp_core::ACTION_DIM,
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
    pub action_dim: usize,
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
        if format_version != 1 {
            return Err(d.err(
                "format_version",
                format!("{format_version} is not supported (expected 1)"),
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
        Ok(Self {
            format_version,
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
        if self.action_dim != robot.action_dim {
            return Err(err(
                "dims.action",
                format!(
                    "bundle has {}, robot {} has {}",
                    self.action_dim, robot.kind, robot.action_dim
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

/// The simulator emulates the UR5e's state layout, so a bundle of either kind runs on both.
fn is_ur_family(kind: &str) -> bool {
    matches!(kind, "sim" | "ur5e")
}
