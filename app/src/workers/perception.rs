//! The perception commands of the robot worker: list the camera's clusters, pick the cluster of
//! a target object, forget the picks. They run on the robot worker's thread (between the steps
//! of a run) because the camera pipeline is the rollout's: a pick is recorded as an event of the
//! episode being recorded, and the picks in force when an episode starts are recorded at its
//! start (`Rollout::begin`).

use crate::report::{Event, PerceptionReport};
use crate::rollout::Rollout;

/// What the app asks of the camera pipeline.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PerceptionCmd {
    /// Captures a fresh frame and lists its clusters.
    List,
    /// Lists the clusters of the latest frame (the last step's), capturing nothing.
    Latest,
    /// Picks cluster `index` of the latest listing as `object` (tracked from then on).
    Pick { object: String, index: usize },
    /// Forgets every pick.
    ClearPicks,
}

/// Why a robot without a camera pipeline has nothing to pick from.
fn no_camera(kind: &str) -> String {
    format!(
        "--robot {kind} takes its target points from the scene itself (the simulator's, or \
         sadp-ursim's embedded one), not from a camera; the camera pipeline runs with --robot \
         sim and SADP_SIM_POINTS=camera, or --robot ur5e and SADP_UR_POINTS=replay:FILE or \
         realsense[:SERIAL] (docs/OPERATOR.md)"
    )
}

/// Runs `cmd` on the rollout's camera pipeline; the event answers it.
pub(crate) fn handle(rollout: &Rollout, cmd: PerceptionCmd) -> Event {
    let Some(handle) = rollout.perception().cloned() else {
        let why = no_camera(&rollout.robot_kind());
        // Listing shows the pane's state; a pick without a camera is the operator's error.
        return Event::Perception(match cmd {
            PerceptionCmd::List | PerceptionCmd::Latest => PerceptionReport::NoCamera(why),
            PerceptionCmd::Pick { .. } | PerceptionCmd::ClearPicks => {
                PerceptionReport::Refused(format!("nothing to pick: {why}"))
            }
        });
    };
    let report = match cmd {
        PerceptionCmd::List => match handle.list() {
            Ok(listing) => PerceptionReport::Listing {
                listing,
                note: None,
            },
            Err(e) => PerceptionReport::Failed(e.to_string()),
        },
        PerceptionCmd::Latest => match handle.listing() {
            Some(listing) => PerceptionReport::Listing {
                listing,
                note: None,
            },
            None => PerceptionReport::Failed("the last capture gave no frame".into()),
        },
        PerceptionCmd::Pick { object, index } => match handle.pick(&object, index) {
            Ok(cluster) => {
                let line = format!("operator picks {object:?}: cluster {cluster}");
                rollout.operator_event(&line);
                match handle.listing() {
                    Some(listing) => PerceptionReport::Listing {
                        listing,
                        note: Some(line),
                    },
                    None => PerceptionReport::Failed("the last capture gave no frame".into()),
                }
            }
            Err(e) => PerceptionReport::Refused(e.to_string()),
        },
        PerceptionCmd::ClearPicks => {
            handle.clear_picks();
            let line = "operator clears every target pick".to_owned();
            rollout.operator_event(&line);
            match handle.listing() {
                Some(listing) => PerceptionReport::Listing {
                    listing,
                    note: Some(line),
                },
                None => PerceptionReport::Cleared(line),
            }
        }
    };
    Event::Perception(report)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use std::sync::Arc;

    use sadp_core::{EpisodeMeta, RECORDER_VERSION, SteppedClock, TaskId};
    use sadp_perception::{
        CameraPose, CameraTargetPoints, PerceptionConfig, PerceptionListing, Playback,
        ReplayCamera, record_sequence,
    };
    use sadp_robot::{Robot, SceneSpec};
    use sadp_sessions::EpisodeReader;
    use sadp_sim::{SimConfig, SimRobot};

    use super::*;
    use crate::rerun_log::RerunLog;
    use crate::rollout::{Drive, Ticker};

    fn listing(event: Event) -> (PerceptionListing, Option<String>) {
        match event {
            Event::Perception(PerceptionReport::Listing { listing, note }) => (listing, note),
            other => panic!("expected a listing, got {other:?}"),
        }
    }

    /// A rollout on the simulator whose camera pipeline replays frames recorded from the
    /// simulator's camera on the same scene.
    fn rollout_with_replay(dir: &std::path::Path) -> Rollout {
        let scene = SceneSpec {
            task: TaskId::PutRubbishInBin,
            seed: 0,
        };
        let seq = dir.join("table.mcap");
        let mut camera_sim = SimRobot::new(SimConfig {
            image_size: (320, 240),
            ..SimConfig::default()
        });
        camera_sim.reset(scene).unwrap();
        record_sequence(&seq, "sim-camera", &mut camera_sim, 3).unwrap();
        let clock = Arc::new(SteppedClock::new(0.0));
        let camera =
            ReplayCamera::open(&seq, Playback::PerCapture { looped: true }, clock.clone()).unwrap();
        let source = CameraTargetPoints::new(
            Box::new(camera),
            CameraPose::FromFrames,
            clock.clone(),
            PerceptionConfig::default(),
        )
        .unwrap();
        let ticker = Ticker::Stepped { clock, dt: 0.1 };
        Rollout::new(Box::new(crate::robots::sim()), ticker, RerunLog::off())
            .with_perception(Some(source.handle()))
    }

    #[test]
    fn picks_on_replayed_frames_are_listed_and_recorded_in_the_episode() {
        let dir = tempfile::tempdir().unwrap();
        let mut rollout = rollout_with_replay(dir.path());
        let (first, _) = listing(handle(&rollout, PerceptionCmd::List));
        assert!(first.clusters.len() >= 2, "{:?}", first.clusters);
        assert!(first.picks.is_empty());
        assert_eq!(first.serial.as_deref(), Some("sim-camera"));

        // Picked before the episode: recorded at its start.
        let (after, note) = listing(handle(
            &rollout,
            PerceptionCmd::Pick {
                object: "bin".into(),
                index: 1,
            },
        ));
        assert_eq!(after.picks.get("bin"), Some(&Some(1)));
        assert!(
            note.unwrap()
                .starts_with("operator picks \"bin\": cluster #1 at (")
        );
        let refused = handle(
            &rollout,
            PerceptionCmd::Pick {
                object: "rubbish".into(),
                index: 99,
            },
        );
        match refused {
            Event::Perception(PerceptionReport::Refused(e)) => {
                assert!(e.contains("no cluster #99 for \"rubbish\""), "{e}")
            }
            other => panic!("{other:?}"),
        }

        let plan =
            sadp_planner::plan_for_task(TaskId::PutRubbishInBin, "put the rubbish in the bin")
                .unwrap();
        let meta = EpisodeMeta {
            instruction: plan.instruction.clone(),
            plan: plan.clone(),
            robot_kind: "sim".into(),
            points_source: Some("camera".into()),
            scene: TaskId::PutRubbishInBin.name().into(),
            seed: 0,
            policy: None,
            recorder_version: RECORDER_VERSION.into(),
            success: None,
            start_time: "2026-12-20T13:00:00Z".into(),
        };
        let sink = crate::workers::sink::sink_factory(dir.path().into(), false)(&meta).unwrap();
        let scene = SceneSpec {
            task: TaskId::PutRubbishInBin,
            seed: 0,
        };
        rollout.begin(plan, scene, Some(sink)).unwrap();
        let tcp = rollout.tcp().unwrap();
        let hold = Drive::Manual {
            action: crate::teleop::twist_action(tcp, [0.0; 6], true, 0.1),
            source: sadp_core::FrameSource::Script,
        };
        rollout.step(hold.clone()).unwrap();
        // Picked during the episode: recorded when it happens.
        let (during, _) = listing(handle(
            &rollout,
            PerceptionCmd::Pick {
                object: "rubbish".into(),
                index: 0,
            },
        ));
        assert_eq!(during.picks.get("rubbish"), Some(&Some(0)));
        rollout.step(hold).unwrap();
        let (path, _) = rollout.finish(None).unwrap().unwrap();

        let events = EpisodeReader::open(&path).unwrap().read().unwrap().events;
        let texts: Vec<&str> = events.iter().map(|e| e.text.as_str()).collect();
        let start = texts
            .iter()
            .find(|t| t.starts_with("target \"bin\": cluster #1 at ("))
            .unwrap_or_else(|| panic!("the pick in force at the start: {texts:?}"));
        assert!(start.contains("points"), "{start}");
        let pick = texts
            .iter()
            .find(|t| t.starts_with("operator picks \"rubbish\": cluster #0 at ("))
            .unwrap_or_else(|| panic!("the pick during the episode: {texts:?}"));
        let at_pick = events.iter().find(|e| e.text == *pick).unwrap().t;
        assert!(
            at_pick > 0.0,
            "recorded at the time of the pick, after the first step"
        );
    }

    #[test]
    fn a_robot_without_a_camera_says_where_its_target_points_come_from() {
        let clock = Arc::new(SteppedClock::new(0.0));
        let ticker = Ticker::Stepped { clock, dt: 0.1 };
        let rollout = Rollout::new(Box::new(crate::robots::sim()), ticker, RerunLog::off());
        match handle(&rollout, PerceptionCmd::List) {
            Event::Perception(PerceptionReport::NoCamera(why)) => {
                assert!(
                    why.starts_with("--robot sim takes its target points"),
                    "{why}"
                );
                assert!(why.contains("SADP_UR_POINTS=replay:FILE"), "{why}");
            }
            other => panic!("{other:?}"),
        }
        let pick = PerceptionCmd::Pick {
            object: "rubbish".into(),
            index: 0,
        };
        match handle(&rollout, pick) {
            Event::Perception(PerceptionReport::Refused(e)) => {
                assert!(e.starts_with("nothing to pick: --robot sim"), "{e}");
            }
            other => panic!("{other:?}"),
        }
    }
}
