//! The plan an instruction decomposes into (DESIGN.md §4.2), validated with errors that name the
//! JSON path at fault, so bad LLM output never reaches the robot.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::CoreError;

/// The closed set of motion primitives the scripted executor runs and the simulator judges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Primitive {
    /// Move the open gripper next to the target, ready to grasp or push it.
    Approach,
    /// Close the gripper on the target.
    Grasp,
    /// Raise the held object to a safe height.
    Lift,
    /// Carry the held object above the target.
    MoveAbove,
    /// Lower the held object onto / into the target.
    Place,
    /// Open the gripper, letting go of the held object.
    Release,
    /// Push the target along the table (or push a drawer shut).
    Push,
    /// Pull the grasped target (e.g. a drawer handle).
    Pull,
    /// Move the gripper away from the target.
    Retreat,
    /// Close an articulated fixture (a lid or a drawer).
    Close,
}

impl Primitive {
    pub const ALL: [Primitive; 10] = [
        Self::Approach,
        Self::Grasp,
        Self::Lift,
        Self::MoveAbove,
        Self::Place,
        Self::Release,
        Self::Push,
        Self::Pull,
        Self::Retreat,
        Self::Close,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Approach => "approach",
            Self::Grasp => "grasp",
            Self::Lift => "lift",
            Self::MoveAbove => "move_above",
            Self::Place => "place",
            Self::Release => "release",
            Self::Push => "push",
            Self::Pull => "pull",
            Self::Retreat => "retreat",
            Self::Close => "close",
        }
    }

    fn vocabulary() -> String {
        Self::ALL.map(|p| p.name()).join(", ")
    }
}

impl fmt::Display for Primitive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Primitive {
    type Err = CoreError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                CoreError::plan(
                    "primitive",
                    format!(
                        "unknown primitive {s:?} (expected one of {})",
                        Self::vocabulary()
                    ),
                )
            })
    }
}

/// One step of a plan: a natural-language subgoal, the primitive that achieves it, and the scene
/// object it acts on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Subgoal {
    pub text: String,
    pub primitive: Primitive,
    pub target: String,
}

/// An ordered, non-empty list of subgoals for an instruction.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Plan {
    pub instruction: String,
    pub objects: Vec<String>,
    pub subgoals: Vec<Subgoal>,
}

impl Plan {
    /// Builds a plan and checks it: non-empty instruction, objects and subgoals, non-empty texts,
    /// every target among the objects.
    pub fn new(
        instruction: impl Into<String>,
        objects: Vec<String>,
        subgoals: Vec<Subgoal>,
    ) -> Result<Self, CoreError> {
        let plan = Self {
            instruction: instruction.into(),
            objects,
            subgoals,
        };
        plan.validate()?;
        Ok(plan)
    }

    /// Checks the invariants of a plan.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.instruction.trim().is_empty() {
            return Err(CoreError::plan("instruction", "must not be empty"));
        }
        if self.objects.is_empty() {
            return Err(CoreError::plan("objects", "must name at least one object"));
        }
        for (i, o) in self.objects.iter().enumerate() {
            if o.trim().is_empty() {
                return Err(CoreError::plan(
                    format!("objects[{i}]"),
                    "must not be empty",
                ));
            }
            if self.objects[..i].contains(o) {
                return Err(CoreError::plan(
                    format!("objects[{i}]"),
                    format!("duplicate object {o:?}"),
                ));
            }
        }
        if self.subgoals.is_empty() {
            return Err(CoreError::plan(
                "subgoals",
                "must contain at least one subgoal",
            ));
        }
        for (i, s) in self.subgoals.iter().enumerate() {
            if s.text.trim().is_empty() {
                return Err(CoreError::plan(
                    format!("subgoals[{i}].text"),
                    "must not be empty",
                ));
            }
            if !self.objects.contains(&s.target) {
                return Err(CoreError::plan(
                    format!("subgoals[{i}].target"),
                    format!(
                        "unknown object {:?} (plan objects: {})",
                        s.target,
                        self.objects.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Parses and validates plan JSON. Unknown fields, missing fields, wrong types, unknown
    /// primitives and unknown targets are errors that name their JSON path.
    pub fn from_json(text: &str) -> Result<Self, CoreError> {
        let value: Value = serde_json::from_str(text).map_err(|e| {
            CoreError::plan("$", format!("not valid JSON ({e}): {}", excerpt(text)))
        })?;
        Self::from_value(&value)
    }

    /// Validates an already-parsed JSON value against the plan schema.
    pub fn from_value(value: &Value) -> Result<Self, CoreError> {
        let obj = as_object(value, "$")?;
        only_fields(obj, "$", &["instruction", "objects", "subgoals"])?;
        let instruction = string_field(obj, "$", "instruction")?;
        let objects = match obj.get("objects") {
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .map(|(i, v)| as_string(v, &format!("objects[{i}]")))
                .collect::<Result<Vec<_>, _>>()?,
            Some(other) => return Err(type_error("objects", "an array of strings", other)),
            None => return Err(CoreError::plan("objects", "missing field")),
        };
        let subgoals = match obj.get("subgoals") {
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .map(|(i, v)| parse_subgoal(v, &format!("subgoals[{i}]")))
                .collect::<Result<Vec<_>, _>>()?,
            Some(other) => return Err(type_error("subgoals", "an array of subgoals", other)),
            None => return Err(CoreError::plan("subgoals", "missing field")),
        };
        Self::new(instruction, objects, subgoals)
    }

    /// Pretty JSON in the schema's field order.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The subgoal texts, in order.
    pub fn texts(&self) -> Vec<String> {
        self.subgoals.iter().map(|s| s.text.clone()).collect()
    }

    /// The JSON schema of a plan (used for structured LLM output and documentation).
    pub fn json_schema() -> Value {
        serde_json::json!({
            "type": "object",
            "additionalProperties": false,
            "required": ["instruction", "objects", "subgoals"],
            "properties": {
                "instruction": {"type": "string", "minLength": 1},
                "objects": {"type": "array", "minItems": 1, "items": {"type": "string", "minLength": 1}},
                "subgoals": {
                    "type": "array", "minItems": 1,
                    "items": {
                        "type": "object",
                        "additionalProperties": false,
                        "required": ["text", "primitive", "target"],
                        "properties": {
                            "text": {"type": "string", "minLength": 1},
                            "primitive": {"type": "string", "enum": Primitive::ALL.map(|p| p.name())},
                            "target": {"type": "string", "minLength": 1}
                        }
                    }
                }
            }
        })
    }
}

impl<'de> Deserialize<'de> for Plan {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(d)?;
        Self::from_value(&value).map_err(serde::de::Error::custom)
    }
}

fn parse_subgoal(value: &Value, path: &str) -> Result<Subgoal, CoreError> {
    let obj = as_object(value, path)?;
    only_fields(obj, path, &["text", "primitive", "target"])?;
    let text = string_field(obj, path, "text")?;
    let primitive_name = string_field(obj, path, "primitive")?;
    let primitive = primitive_name.parse::<Primitive>().map_err(|_| {
        CoreError::plan(
            format!("{path}.primitive"),
            format!(
                "unknown primitive {primitive_name:?} (expected one of {})",
                Primitive::vocabulary()
            ),
        )
    })?;
    let target = string_field(obj, path, "target")?;
    Ok(Subgoal {
        text,
        primitive,
        target,
    })
}

type Object = serde_json::Map<String, Value>;

fn as_object<'a>(value: &'a Value, path: &str) -> Result<&'a Object, CoreError> {
    value
        .as_object()
        .ok_or_else(|| type_error(path, "an object", value))
}

fn as_string(value: &Value, path: &str) -> Result<String, CoreError> {
    value
        .as_str()
        .map(str::to_owned)
        .ok_or_else(|| type_error(path, "a string", value))
}

fn string_field(obj: &Object, path: &str, name: &str) -> Result<String, CoreError> {
    let full = if path == "$" {
        name.to_owned()
    } else {
        format!("{path}.{name}")
    };
    match obj.get(name) {
        Some(v) => as_string(v, &full),
        None => Err(CoreError::plan(full, "missing field")),
    }
}

fn only_fields(obj: &Object, path: &str, allowed: &[&str]) -> Result<(), CoreError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(CoreError::plan(
            path,
            format!("unknown field {k:?} (allowed: {})", allowed.join(", ")),
        )),
        None => Ok(()),
    }
}

fn type_error(path: &str, expected: &str, got: &Value) -> CoreError {
    CoreError::plan(
        path,
        format!("expected {expected}, got {}", excerpt(&got.to_string())),
    )
}

fn excerpt(text: &str) -> String {
    const MAX: usize = 120;
    let flat: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if flat.chars().count() > MAX {
        format!("{:?}…", flat.chars().take(MAX).collect::<String>())
    } else {
        format!("{flat:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUBBISH: &str = r#"{"instruction": "put the rubbish in the bin",
     "objects": ["rubbish", "bin"],
     "subgoals": [
       {"text": "grasp the rubbish", "primitive": "grasp", "target": "rubbish"},
       {"text": "lift the rubbish to a safe height", "primitive": "lift", "target": "rubbish"},
       {"text": "move the rubbish above the bin", "primitive": "move_above", "target": "bin"},
       {"text": "release the rubbish into the bin", "primitive": "release", "target": "bin"}]}"#;

    #[test]
    fn parses_the_design_example_and_round_trips() {
        let plan = Plan::from_json(RUBBISH).unwrap();
        assert_eq!(plan.subgoals.len(), 4);
        assert_eq!(plan.subgoals[2].primitive, Primitive::MoveAbove);
        assert_eq!(Plan::from_json(&plan.to_json()).unwrap(), plan);
    }

    #[test]
    fn errors_name_the_path() {
        let cases = [
            ("not json", "plan $: not valid JSON"),
            (
                r#"{"instruction": "x", "objects": ["a"], "subgoals": []}"#,
                "plan subgoals: must contain",
            ),
            (
                r#"{"instruction": "x", "objects": ["a"], "subgoals": [{"text": "t", "primitive": "jump", "target": "a"}]}"#,
                "plan subgoals[0].primitive: unknown primitive \"jump\"",
            ),
            (
                r#"{"instruction": "x", "objects": ["a"], "subgoals": [{"text": "t", "primitive": "grasp", "target": "b"}]}"#,
                "plan subgoals[0].target: unknown object \"b\"",
            ),
            (
                r#"{"instruction": "x", "objects": ["a"], "subgoals": [{"text": "t", "primitive": "grasp"}]}"#,
                "plan subgoals[0].target: missing field",
            ),
            (
                r#"{"instruction": "x", "objects": "a", "subgoals": []}"#,
                "plan objects: expected an array",
            ),
            (
                r#"{"instruction": "x", "objects": ["a"], "subgoals": [], "extra": 1}"#,
                "unknown field \"extra\"",
            ),
        ];
        for (input, expected) in cases {
            let err = Plan::from_json(input).unwrap_err().to_string();
            assert!(err.contains(expected), "{input} -> {err}");
        }
    }

    #[test]
    fn schema_lists_every_primitive() {
        let schema = Plan::json_schema();
        let names = &schema["properties"]["subgoals"]["items"]["properties"]["primitive"]["enum"];
        assert_eq!(names.as_array().unwrap().len(), Primitive::ALL.len());
    }
}
