//! Reading a chat-completions response: the message content, stripped of Markdown code fences,
//! parsed and validated as a plan against the scene's objects.

use sadp_core::Plan;
use serde_json::Value;

use crate::PlanError;
use crate::planner::{check_scene_objects, excerpt};

const EXCERPT: usize = 200;

/// The plan in a chat-completions response body, or the one error that says what is wrong.
pub(crate) fn plan_from_response(
    url: &str,
    body: &str,
    scene_objects: &[String],
) -> Result<Plan, PlanError> {
    let bad = |reason: &str| PlanError::BadResponse {
        url: url.to_owned(),
        reason: reason.to_owned(),
        excerpt: excerpt(body, EXCERPT),
    };
    let value: Value = serde_json::from_str(body).map_err(|_| bad("the body is not JSON"))?;
    let message = &value["choices"][0]["message"];
    if let Some(refusal) = message["refusal"].as_str().filter(|r| !r.is_empty()) {
        return Err(PlanError::BadResponse {
            url: url.to_owned(),
            reason: "the model refused".to_owned(),
            excerpt: excerpt(refusal, EXCERPT),
        });
    }
    let content = message["content"]
        .as_str()
        .ok_or_else(|| bad("no choices[0].message.content string"))?;
    let json = strip_fences(content);
    let plan = Plan::from_json(json).map_err(|source| PlanError::InvalidPlan {
        source,
        excerpt: excerpt(content, EXCERPT),
    })?;
    check_scene_objects(&plan, scene_objects)?;
    Ok(plan)
}

/// The text inside a ```json … ``` fence, or the trimmed text itself.
fn strip_fences(content: &str) -> &str {
    let t = content.trim();
    match t.strip_prefix("```") {
        Some(rest) => {
            let rest = rest.trim_start_matches(|c: char| c.is_ascii_alphabetic());
            rest.strip_suffix("```").unwrap_or(rest).trim()
        }
        None => t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrap(content: &str) -> String {
        serde_json::json!({"choices": [{"message": {"role": "assistant", "content": content}}]})
            .to_string()
    }

    const PLAN: &str = r#"{"instruction":"open the drawer","objects":["drawer","handle"],"subgoals":[{"text":"grasp the handle","primitive":"grasp","target":"handle"},{"text":"pull the drawer open","primitive":"pull","target":"drawer"}]}"#;

    #[test]
    fn fenced_and_plain_content_parse() {
        let scene = vec!["drawer".into(), "handle".into()];
        let a = plan_from_response("u", &wrap(PLAN), &scene).unwrap();
        let b = plan_from_response("u", &wrap(&format!("```json\n{PLAN}\n```")), &scene).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.subgoals.len(), 2);
    }

    #[test]
    fn each_failure_names_the_offending_text() {
        let scene: Vec<String> = vec!["drawer".into(), "handle".into()];
        let err = plan_from_response("u", "<html>oops</html>", &scene)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("not JSON") && err.contains("<html>oops</html>"),
            "{err}"
        );
        let err = plan_from_response("u", r#"{"choices": []}"#, &scene)
            .unwrap_err()
            .to_string();
        assert!(err.contains("choices[0].message.content"), "{err}");
        let err = plan_from_response("u", &wrap("Sure! First grasp the handle."), &scene)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("not valid JSON") && err.contains("Sure! First grasp"),
            "{err}"
        );
        let other_scene = vec!["drawer".to_owned()];
        let err = plan_from_response("u", &wrap(PLAN), &other_scene)
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"handle\" is not in the scene"), "{err}");
        let refusal = serde_json::json!({"choices": [{"message": {"content": null, "refusal": "I cannot help"}}]}).to_string();
        let err = plan_from_response("u", &refusal, &scene)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("refused") && err.contains("I cannot help"),
            "{err}"
        );
    }
}
