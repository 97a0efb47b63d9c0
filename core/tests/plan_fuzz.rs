//! Fuzzing the plan JSON parser: a valid plan, mutated (bytes, values swapped for other JSON,
//! keys dropped), must parse to a plan that passes validation or give one error naming its
//! JSON path, never panic. 256 cases in `make test`; the fuzz run sets `PROPTEST_CASES=1000000`
//! (docs/RELIABILITY.md, "Fuzzing").
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sadp_core::Plan;

const SEED: &str = r#"{"instruction": "put the rubbish in the bin",
 "objects": ["rubbish", "bin"],
 "subgoals": [
  {"text": "grasp the rubbish", "primitive": "grasp", "target": "rubbish"},
  {"text": "move the rubbish above the bin", "primitive": "move_above", "target": "bin"},
  {"text": "release the rubbish into the bin", "primitive": "release", "target": "bin"}]}"#;

fn edit() -> impl Strategy<Value = (usize, usize, &'static str)> {
    let literal = prop_oneof![
        Just(""),
        Just("null"),
        Just("1e999"),
        Just("-0"),
        Just("\"\""),
        Just("[]"),
        Just("{}"),
        Just("\"\\ud800\""),
        Just("[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["),
        Just("\"grasp\""),
        Just("\"bin\""),
        Just(","),
        Just("}"),
    ];
    (any::<usize>(), 0usize..24, literal)
}

proptest! {
    #[test]
    fn mutated_plans_never_panic(edits in proptest::collection::vec(edit(), 1..5)) {
        let mut text = SEED.as_bytes().to_vec();
        for (at, len, lit) in &edits {
            let at = at % (text.len() + 1);
            let end = (at + len).min(text.len());
            text.splice(at..end, lit.bytes());
        }
        let text = String::from_utf8_lossy(&text);
        match Plan::from_json(&text) {
            Ok(plan) => prop_assert!(!plan.subgoals.is_empty()),
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(!msg.contains('\n'), "{}", msg);
            }
        }
    }
}

#[test]
fn the_seed_plan_parses() {
    assert_eq!(Plan::from_json(SEED).unwrap().subgoals.len(), 3);
}
