//! Acceptance of the scripted executor in the simulator: for each of the nine task families, the
//! first 30 seeds keep at least 28 successful demonstrations, and every kept demonstration's
//! label set matches the executor's segment ends (one segment per subgoal, 0 on each end).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns

use sadp_core::{Plan, TaskId};
use sadp_executor::{Demonstration, ExecutorConfig, execute};
use sadp_planner::{BuiltinPlanner, Planner};
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::SimRobot;

/// The built-in plan of `task`, its demonstration in scene `seed` (executor seed `seed`) and the
/// simulator it ran in.
fn demonstrate(task: TaskId, seed: u64, config: ExecutorConfig) -> (Plan, Demonstration, SimRobot) {
    let plan = BuiltinPlanner::new().plan(task.instruction(), &[]).unwrap();
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec { task, seed }).unwrap();
    sim.set_target_objects(&plan.objects).unwrap();
    let config = ExecutorConfig { seed, ..config };
    let demo = execute(&mut sim, &plan, &config).unwrap();
    (plan, demo, sim)
}

fn run(task: TaskId, seed: u64) -> (bool, Option<String>) {
    let (plan, demo, sim) = demonstrate(task, seed, ExecutorConfig::default());
    if demo.success {
        let labels = demo.labels(&plan).unwrap();
        assert_eq!(labels.segments().len(), plan.subgoals.len());
        let ends: Vec<u32> = labels.segments().iter().map(|s| s.last).collect();
        assert_eq!(ends, demo.segment_ends);
        let cont = labels.continuation();
        assert_eq!(
            cont.iter().filter(|&&y| y == 0).count(),
            plan.subgoals.len()
        );
        for (i, step) in demo.steps.iter().enumerate() {
            let seg = labels.segment_of(i as u32).unwrap() as u32;
            assert_eq!(step.subgoal_index, seg, "step {i}");
        }
        assert!(sim.task_success());
        demo.check().unwrap();
        // Every TCP quaternion is in the tool-down hemisphere (qx > 0 near tool-down).
        for (i, step) in demo.steps.iter().enumerate() {
            let q = step.observation.proprio.tcp.orientation;
            assert!(q[0] > 0.0, "step {i}: observed quaternion {q:?}");
            assert!(step.action.tcp.orientation[0] > 0.0, "step {i}");
        }
    }
    (demo.success, demo.failure)
}

#[test]
fn every_family_keeps_at_least_28_of_30() {
    let mut report = Vec::new();
    let mut ok = true;
    for task in TaskId::ALL {
        let mut kept = 0;
        let mut first_failure = None;
        for seed in 0..30 {
            let (success, failure) = run(task, seed);
            if success {
                kept += 1;
            } else if first_failure.is_none() {
                first_failure = Some(format!("seed {seed}: {}", failure.unwrap_or_default()));
            }
        }
        report.push(format!(
            "{task}: {kept}/30 {}",
            first_failure.unwrap_or_default()
        ));
        ok &= kept >= 28;
    }
    println!("{}", report.join("\n"));
    assert!(ok, "{}", report.join("\n"));
}

/// Corrective demonstrations: with a perturbation the scripted grasp still succeeds and keeps the
/// data rules, the recorded commands are the scripted ones (the first segment's path starts where
/// the unperturbed one does), and on travel steps the next frame observes the TCP off the previous
/// recorded command by up to the perturbation (the offset the next action corrects); with 0 the
/// demonstration is exactly the unperturbed one.
#[test]
fn a_perturbed_demonstration_observes_the_offset_and_records_the_scripted_command() {
    let demo = |seed: u64, perturbation: f64| {
        let config = ExecutorConfig {
            perturbation,
            ..ExecutorConfig::default()
        };
        demonstrate(TaskId::OpenDrawer, seed, config).1
    };
    let clean = demo(3, 0.0);
    assert_eq!(clean, demo(3, 0.0), "the executor is deterministic");
    let perturbed = demo(3, 0.008);
    assert!(perturbed.success, "{:?}", perturbed.failure);
    perturbed.check().unwrap();
    assert_eq!(perturbed.steps[0].action, clean.steps[0].action);
    // How far each observed TCP is from the command recorded on the frame before it.
    let offsets = |d: &Demonstration| -> Vec<f64> {
        d.steps
            .windows(2)
            .filter(|w| w[0].subgoal_index == 0 && w[1].subgoal_index == 0)
            .map(|w| {
                let (c, o) = (
                    w[0].action.tcp.position,
                    w[1].observation.proprio.tcp.position,
                );
                (0..3).map(|i| (c[i] - o[i]).abs()).fold(0.0, f64::max)
            })
            .collect()
    };
    let (clean_off, perturbed_off) = (offsets(&clean), offsets(&perturbed));
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    assert!(max(&clean_off) < 0.002, "clean: {clean_off:?}");
    assert!(
        max(&perturbed_off) > 0.004 && max(&perturbed_off) < 0.008 + 0.002,
        "perturbed: {perturbed_off:?}"
    );
}

/// With hesitations the arm stops inside the push: frames at rest after a moving frame that are
/// not the segment's end (label 1), each recording a command that steps on from the observed
/// TCP; the demonstration keeps the rules and completes. Without them, the push's only such frame
/// is its end.
#[test]
fn a_hesitating_demonstration_stops_mid_push_and_records_the_step_on() {
    let stops = |hesitation: f64| {
        let config = ExecutorConfig {
            hesitation,
            ..ExecutorConfig::default()
        };
        let (plan, demo, _) = demonstrate(TaskId::CloseDrawer, 3, config);
        assert!(demo.success, "{:?}", demo.failure);
        demo.check().unwrap();
        let labels = demo.labels(&plan).unwrap().continuation();
        let at_rest = |k: usize| {
            demo.steps[k]
                .observation
                .proprio
                .joint_velocities
                .iter()
                .all(|v| v.abs() < 1e-9)
        };
        let push = |k: usize| demo.steps[k].subgoal_index == 1;
        (1..demo.steps.len())
            .filter(|&k| push(k) && push(k - 1) && at_rest(k) && !at_rest(k - 1) && labels[k] == 1)
            .map(|k| {
                let (c, o) = (
                    demo.steps[k].action.tcp.position,
                    demo.steps[k].observation.proprio.tcp.position,
                );
                (0..3).map(|i| (c[i] - o[i]).powi(2)).sum::<f64>().sqrt()
            })
            .collect::<Vec<f64>>()
    };
    assert_eq!(
        stops(0.0),
        Vec::<f64>::new(),
        "a clean push stops only at its end"
    );
    let steps_on = stops(0.3);
    assert!(!steps_on.is_empty(), "no stop inside the push");
    assert!(
        steps_on.iter().all(|&d| d > 0.01),
        "each stop records the step on: {steps_on:?}"
    );
}

/// The scripted operator's takeover: from a state a policy left (here: an arm moved off the
/// start, the first two subgoals done by the executor and the object held), `execute_from`
/// finishes the plan and the task succeeds; starting past the plan is refused.
#[test]
fn execute_from_finishes_a_task_from_the_state_it_finds() {
    use sadp_executor::execute_from;
    let task = TaskId::PutRubbishInBin;
    let plan = BuiltinPlanner::new().plan(task.instruction(), &[]).unwrap();
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec { task, seed: 3 }).unwrap();
    sim.set_target_objects(&plan.objects).unwrap();
    // A wandering start: a few steps away from the start pose, gripper half closed.
    let start = sim.observe().unwrap().proprio.tcp;
    for k in 1..=5 {
        let mut p = start.position;
        p[1] += 0.02 * f64::from(k);
        p[2] += 0.01 * f64::from(k);
        let tcp = sadp_core::Pose::new(p, start.orientation).unwrap();
        sim.apply(&sadp_core::Action::new(tcp, 0.5).unwrap())
            .unwrap();
    }
    let config = ExecutorConfig {
        seed: 3,
        ..ExecutorConfig::default()
    };
    // The first two subgoals (grasp, lift) as a plan of their own, then the rest from index 2
    // with the rubbish held.
    let first_two = Plan {
        subgoals: plan.subgoals[..2].to_vec(),
        ..plan.clone()
    };
    let part = execute_from(&mut sim, &first_two, 0, None, &config).unwrap();
    assert_eq!(part.segment_ends.len(), 2, "{:?}", part.failure);
    let rest = execute_from(&mut sim, &plan, 2, Some("rubbish"), &config).unwrap();
    assert!(rest.success, "{:?}", rest.failure);
    assert_eq!(rest.segment_ends.len(), plan.subgoals.len() - 2);
    assert!(rest.steps.iter().all(|s| s.subgoal_index >= 2));
    rest.check().unwrap();
    let past = execute_from(&mut sim, &plan, plan.subgoals.len(), None, &config).unwrap_err();
    assert!(past.contains("no subgoal"), "{past}");
}
