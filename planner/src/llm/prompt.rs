//! The VoxPoser-style planning prompt: the scene's objects, the primitive vocabulary with what
//! each one does, the output format and one worked example; and the request body with a strict
//! JSON-schema `response_format`.

use sadp_core::{Plan, Primitive, TaskId};
use serde_json::{Value, json};

use crate::families::plan_for_task;

/// What each primitive does, as the model is told.
fn describe(p: Primitive) -> &'static str {
    match p {
        Primitive::Approach => {
            "move the open gripper next to the target, ready to grasp or push it"
        }
        Primitive::Grasp => "move to the target and close the gripper on it",
        Primitive::Lift => "raise the held object (the target) to a safe height",
        Primitive::MoveAbove => "carry the held object to above the target",
        Primitive::Place => "lower the held object onto or into the target",
        Primitive::Release => {
            "open the gripper, letting go of the held object onto or into the target"
        }
        Primitive::Push => "push an object along the table onto the target",
        Primitive::Pull => "pull the grasped handle so that the target (a drawer) opens",
        Primitive::Retreat => "move the gripper away from the target",
        Primitive::Close => "close the target articulated fixture (a drawer or a lid)",
    }
}

/// The system message.
pub(crate) fn system_prompt(scene_objects: &[String]) -> String {
    let objects = if scene_objects.is_empty() {
        crate::OBJECT_NAMES.join(", ")
    } else {
        scene_objects.join(", ")
    };
    let vocabulary: String = Primitive::ALL
        .iter()
        .map(|p| format!("- {}: {}\n", p.name(), describe(*p)))
        .collect();
    let example = plan_for_task(
        TaskId::PutRubbishInBin,
        TaskId::PutRubbishInBin.instruction(),
    )
    .map(|p| serde_json::to_string(&p).unwrap_or_default())
    .unwrap_or_default();
    format!(
        "You are the task planner of a robot arm with a parallel gripper on a table.\n\
         Decompose the operator's instruction into an ordered list of subgoals. Each subgoal has a \
         short natural-language text (imperative, naming the object), one motion primitive, and the \
         scene object it acts on (its target). A heuristic motion planner executes the primitives \
         in order from the objects' poses.\n\n\
         Objects in the scene (use these names exactly, and only these): {objects}\n\n\
         Motion primitives (use only these names):\n{vocabulary}\n\
         Answer with one JSON object and nothing else: {{\"instruction\": the instruction as \
         given, \"objects\": the scene objects the plan uses, \"subgoals\": [{{\"text\", \
         \"primitive\", \"target\"}}, …]}}.\n\n\
         Example.\nInstruction: {}\nAnswer: {example}\n",
        TaskId::PutRubbishInBin.instruction()
    )
}

/// The plan schema for structured output: object names restricted to the scene's, and only the
/// keywords OpenAI's strict mode accepts (our own validation checks the rest).
pub(crate) fn response_schema(scene_objects: &[String]) -> Value {
    let mut schema = Plan::json_schema();
    strip_keywords(&mut schema, &["minLength", "minItems"]);
    if !scene_objects.is_empty() {
        let names = json!(scene_objects);
        schema["properties"]["objects"]["items"]["enum"] = names.clone();
        schema["properties"]["subgoals"]["items"]["properties"]["target"]["enum"] = names;
    }
    schema
}

fn strip_keywords(value: &mut Value, keys: &[&str]) {
    match value {
        Value::Object(map) => {
            for k in keys {
                map.remove(*k);
            }
            map.values_mut().for_each(|v| strip_keywords(v, keys));
        }
        Value::Array(items) => items.iter_mut().for_each(|v| strip_keywords(v, keys)),
        _ => {}
    }
}

/// The chat-completions request body (temperature 0, strict JSON-schema output).
pub(crate) fn request_body(model: &str, instruction: &str, scene_objects: &[String]) -> Value {
    json!({
        "model": model,
        "temperature": 0,
        "messages": [
            {"role": "system", "content": system_prompt(scene_objects)},
            {"role": "user", "content": format!("Instruction: {}", instruction.trim())}
        ],
        "response_format": {
            "type": "json_schema",
            "json_schema": {"name": "plan", "strict": true, "schema": response_schema(scene_objects)}
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prompt_lists_objects_and_every_primitive() {
        let scene = vec!["drawer".to_owned(), "handle".to_owned()];
        let prompt = system_prompt(&scene);
        assert!(prompt.contains(
            "Objects in the scene (use these names exactly, and only these): drawer, handle"
        ));
        for p in Primitive::ALL {
            assert!(prompt.contains(&format!("- {}:", p.name())), "{p}");
        }
        let body = request_body("gpt-4o", " open the drawer ", &scene);
        assert_eq!(body["temperature"], 0);
        assert_eq!(
            body["messages"][1]["content"],
            "Instruction: open the drawer"
        );
        let schema = &body["response_format"]["json_schema"]["schema"];
        assert_eq!(
            schema["properties"]["subgoals"]["items"]["properties"]["target"]["enum"],
            json!(scene)
        );
        assert!(!schema.to_string().contains("minLength"));
    }
}
