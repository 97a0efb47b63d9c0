//! The LLM planner against a local replay server. The real API (api.openai.com) cannot be reached
//! from the test machine, so these tests replay recorded-style chat-completion responses over a
//! loopback TCP listener: a valid plan, a non-JSON answer, an unknown primitive, HTTP 500, and an
//! answer slower than the timeout. Each failure must be one clear error and no plan (so nothing
//! can reach the robot).

#[path = "support/replay_server.rs"]
mod replay_server;

use std::time::Duration;

use replay_server::{Reply, serve};
use sadp_core::Primitive;
use sadp_planner::{LlmConfig, LlmPlanner, PlanError, Planner};

const OK: &str = include_str!("fixtures/open_drawer_ok.json");
const UNKNOWN_PRIMITIVE: &str = include_str!("fixtures/unknown_primitive.json");
const NOT_JSON: &str = include_str!("fixtures/not_json.json");

fn scene() -> Vec<String> {
    vec!["drawer".into(), "handle".into()]
}

fn planner(url: &str, timeout: Duration, retries: u32) -> LlmPlanner {
    LlmPlanner::new(LlmConfig {
        url: url.to_owned(),
        model: "gpt-4o".into(),
        api_key: Some("sk-test-not-a-real-key".into()),
        timeout,
        retries,
        backoff: Duration::ZERO,
    })
    .expect("the HTTP client builds")
}

#[test]
fn valid_response_gives_the_expected_plan_and_the_request_is_well_formed() {
    let (url, requests) = serve(vec![Reply::ok(OK)]);
    let plan = planner(&url, Duration::from_secs(5), 0)
        .plan("open the drawer", &scene())
        .unwrap();
    assert_eq!(plan.instruction, "open the drawer");
    assert_eq!(plan.objects, ["drawer", "handle"]);
    let prims: Vec<_> = plan.subgoals.iter().map(|s| s.primitive).collect();
    assert_eq!(
        prims,
        [Primitive::Grasp, Primitive::Pull, Primitive::Release]
    );
    assert_eq!(plan.subgoals[1].text, "pull the drawer open");

    let req = requests.recv().unwrap();
    assert_eq!(req.line, "POST /v1/chat/completions HTTP/1.1");
    let auth = req
        .headers
        .iter()
        .find(|(k, _)| k == "authorization")
        .unwrap();
    assert_eq!(auth.1, "Bearer sk-test-not-a-real-key");
    let body: serde_json::Value = serde_json::from_str(&req.body).unwrap();
    assert_eq!(body["model"], "gpt-4o");
    assert_eq!(body["temperature"], 0);
    assert_eq!(body["response_format"]["type"], "json_schema");
    let system = body["messages"][0]["content"].as_str().unwrap();
    assert!(
        system.contains("drawer, handle") && system.contains("- move_above:"),
        "{system}"
    );
    assert_eq!(
        body["messages"][1]["content"],
        "Instruction: open the drawer"
    );
}

fn single_error(reply: Reply, timeout: Duration, retries: u32) -> (PlanError, usize) {
    let replies = vec![reply; retries as usize + 1];
    let (url, requests) = serve(replies);
    let result = planner(&url, timeout, retries).plan("open the drawer", &scene());
    let err = match result {
        Ok(plan) => panic!("a plan reached the caller: {plan:?}"),
        Err(e) => e,
    };
    (err, requests.try_iter().count())
}

#[test]
fn non_json_answer_is_one_error_quoting_it_without_retry() {
    let (err, attempts) = single_error(Reply::ok(NOT_JSON), Duration::from_secs(5), 2);
    let msg = err.to_string();
    assert!(matches!(err, PlanError::InvalidPlan { .. }), "{err:?}");
    assert!(msg.contains("not valid JSON"), "{msg}");
    assert!(
        msg.contains("Sure! To open the drawer"),
        "quotes the output: {msg}"
    );
    assert_eq!(attempts, 1, "an invalid plan is not retried");
}

#[test]
fn unknown_primitive_is_one_error_naming_it() {
    let (err, attempts) = single_error(Reply::ok(UNKNOWN_PRIMITIVE), Duration::from_secs(5), 2);
    let msg = err.to_string();
    assert!(
        msg.contains("subgoals[1].primitive: unknown primitive \"yank\""),
        "{msg}"
    );
    assert!(msg.contains("expected one of approach, grasp"), "{msg}");
    assert_eq!(attempts, 1);
}

#[test]
fn http_500_is_retried_then_one_error() {
    let (err, attempts) = single_error(
        Reply::status(500, r#"{"error":{"message":"The server had an error"}}"#),
        Duration::from_secs(5),
        2,
    );
    let msg = err.to_string();
    assert!(msg.contains("answered HTTP 500"), "{msg}");
    assert!(msg.contains("The server had an error"), "{msg}");
    assert!(msg.contains("gave up after 3 attempts"), "{msg}");
    assert_eq!(attempts, 3);
    assert!(!msg.contains("sk-test"), "the key never appears: {msg}");
}

#[test]
fn http_400_is_not_retried() {
    let (err, attempts) = single_error(
        Reply::status(
            400,
            r#"{"error":{"message":"Invalid schema for response_format"}}"#,
        ),
        Duration::from_secs(5),
        2,
    );
    assert!(
        matches!(err, PlanError::Http { status: 400, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("Invalid schema"), "{err}");
    assert_eq!(attempts, 1);
}

#[test]
fn slower_than_timeout_is_one_timeout_error() {
    let (err, attempts) = single_error(
        Reply::slow(Duration::from_secs(3), OK),
        Duration::from_millis(300),
        1,
    );
    let msg = err.to_string();
    assert!(msg.contains("did not answer within 0.3 s"), "{msg}");
    assert!(msg.contains("gave up after 2 attempts"), "{msg}");
    assert_eq!(attempts, 2);
}

#[test]
fn unreachable_endpoint_is_a_transport_error() {
    // A port nothing listens on: bind, take the port, drop the listener.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let err = planner(
        &format!("http://127.0.0.1:{port}/v1"),
        Duration::from_secs(2),
        0,
    )
    .plan("open the drawer", &scene())
    .unwrap_err();
    assert!(matches!(err, PlanError::Transport { .. }), "{err:?}");
    assert!(
        err.to_string().contains(&format!("127.0.0.1:{port}")),
        "{err}"
    );
}
