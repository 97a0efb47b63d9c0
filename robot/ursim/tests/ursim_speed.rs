//! `UrSimConfig::speed`: the emulated controller running faster than real time. Emulated time
//! advances `speed` times faster than the wall clock, a `Ur5eRobot` drives the arm through it
//! without a fault, speed 1 stays real time, and bad speeds are refused in one line.
//!
//! The measurement behind `MAX_SPEED` (docs/PERFORMANCE.md) is the ignored test at the end:
//! `cargo test --release -p sadp-ursim --test ursim_speed -- --ignored --nocapture`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::time::{Duration, Instant};

use sadp_core::{Action, Pose, TaskId};
use sadp_robot::{Robot, SceneSpec};
use sadp_ur5e::Ur5eRobot;
use sadp_ursim::{Fault, MAX_SPEED, RobotScene, UrSim, UrSimConfig, UrSimError};
use ur5e_common::{config, dist, wait_for};

/// An emulator on free loopback ports at `speed`, booted powered off (the client powers it up).
fn sim_at(speed: f64) -> UrSim {
    UrSim::start(UrSimConfig {
        unlock_delay_s: 0.3,
        speed,
        ..UrSimConfig::default()
    })
    .expect("emulator starts on free ports")
}

/// Emulated seconds and wall seconds over about `wall` of wall time.
fn advance(sim: &UrSim, wall: Duration) -> (f64, f64) {
    let (t0, w0) = (sim.snapshot().time, Instant::now());
    std::thread::sleep(wall);
    let (t1, w1) = (sim.snapshot().time, Instant::now());
    (t1 - t0, (w1 - w0).as_secs_f64())
}

#[test]
fn emulated_time_runs_speed_times_faster_than_the_wall_clock() {
    let sim = sim_at(5.0);
    let (emulated, wall) = advance(&sim, Duration::from_secs(1));
    assert!(
        emulated >= 4.0 * wall,
        "speed 5: {emulated:.3} s emulated in {wall:.3} s of wall time"
    );
    assert!(
        emulated <= 5.0 * wall * 1.05 + 0.01,
        "speed 5 ran ahead: {emulated:.3} s emulated in {wall:.3} s"
    );
}

#[test]
fn speed_1_is_real_time() {
    let sim = sim_at(1.0);
    let (emulated, wall) = advance(&sim, Duration::from_secs(1));
    assert!(
        emulated <= 1.3 * wall,
        "speed 1: {emulated:.3} s emulated in {wall:.3} s of wall time"
    );
    assert!(emulated > 0.5 * wall, "speed 1 stalled: {emulated:.3} s");
}

#[test]
fn bad_speeds_are_refused_in_one_line() {
    for speed in [0.0, 0.5, -1.0, f64::NAN, f64::INFINITY, MAX_SPEED + 1.0] {
        match UrSim::start(UrSimConfig {
            speed,
            ..UrSimConfig::default()
        }) {
            Err(e @ UrSimError::Speed(_)) => {
                let line = e.to_string();
                assert_eq!(line.lines().count(), 1, "{line}");
                assert!(line.contains("speed"), "{line}");
            }
            Err(e) => panic!("speed {speed}: {e}"),
            Ok(_) => panic!("speed {speed} was accepted"),
        }
    }
    for speed in [1.0, MAX_SPEED] {
        let sim = UrSim::start(UrSimConfig {
            speed,
            ..UrSimConfig::default()
        });
        assert!(sim.is_ok(), "speed {speed}: {sim:?}");
    }
}

/// The binary's start-up line names a speed other than 1 (and only then).
#[test]
fn the_listening_line_names_the_speed() {
    use std::io::BufRead;
    for (args, want) in [(&["--speed", "5"][..], Some(" speed 5")), (&[][..], None)] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sadp-ursim"))
            .args(["--port-base", "0"])
            .args(args)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(line.starts_with("sadp-ursim listening"), "{line}");
        match want {
            Some(w) => assert!(line.trim_end().ends_with(w), "{line}"),
            None => assert!(!line.contains("speed"), "{line}"),
        }
    }
}

fn step(robot: &mut Ur5eRobot, d: [f64; 3], gripper: f64) -> [f64; 3] {
    let tcp = robot.observe().unwrap().proprio.tcp;
    let goal = std::array::from_fn(|i| tcp.position[i] + d[i]);
    let action = Action::new(Pose::new(goal, tcp.orientation).unwrap(), gripper).unwrap();
    let report = robot.apply(&action).expect("apply at speed 5");
    assert!(report.clamped.is_empty(), "{:?}", report.clamped);
    goal
}

/// An episode's worth of policy steps at speed 5: connect (power up, program upload), 20 servo
/// steps of 1 cm with a gripper close and open among them; every step settles, nothing faults,
/// the servo program keeps running (its RTDE watchdog is 100 ms of emulated time, 20 ms of wall
/// time here), and the observations' controller time runs ahead of the wall clock.
#[test]
fn a_client_drives_the_arm_at_speed_5() {
    let sim = sim_at(5.0);
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let t0 = robot.observe().unwrap().t;
    let w0 = Instant::now();
    for i in 0..20 {
        let dy = if (i / 5) % 2 == 0 { 0.01 } else { -0.01 };
        let gripper = if (5..15).contains(&i) { 0.0 } else { 1.0 };
        let goal = step(&mut robot, [0.0, dy, 0.0], gripper);
        let at = robot.observe().unwrap().proprio.tcp.position;
        assert!(dist(&at, &goal) < 1.5e-3, "step {i}: {at:?} vs {goal:?}");
        assert_eq!(robot.fault(), None, "step {i}");
    }
    let emulated = robot.observe().unwrap().t - t0;
    let wall = w0.elapsed().as_secs_f64();
    let s = sim.snapshot();
    assert!(s.program_running, "{:?}", s.last_stop_reason);
    assert_eq!(s.digital_out & 1, 0, "the gripper is open again");
    assert!(
        emulated > 2.0 * wall,
        "{emulated:.3} s emulated in {wall:.3} s of wall time"
    );
}

/// A 60 ms stall of the link (packages held back: the driver answers none) is 300 ms of
/// emulated time at speed 5, three times the servo program's 100 ms watchdog; in real time it is
/// not a fault, and at speed 5 it is not either: the clock runs in real time while the client
/// is behind.
#[test]
fn a_short_client_stall_does_not_trip_the_watchdog_at_speed_5() {
    let sim = sim_at(5.0);
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    step(&mut robot, [0.0, 0.01, 0.0], 1.0);
    sim.inject(Fault::LatePackets { ms: 60 });
    std::thread::sleep(Duration::from_millis(300));
    let s = sim.snapshot();
    assert!(s.program_running, "{:?}", s.last_stop_reason);
    step(&mut robot, [0.0, -0.01, 0.0], 1.0);
    assert_eq!(robot.fault(), None);
}

/// A client gone silent still trips the watchdog at speed 5, after the emulated 100 ms of which
/// the last 80 run in real time (20 ms of wall time at full speed would be 4 ms + 80 ms).
#[test]
fn a_silent_client_still_trips_the_watchdog_at_speed_5() {
    let sim = sim_at(5.0);
    let robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let t0 = Instant::now();
    drop(robot); // closes RTDE; the servo program keeps running, its watchdog armed
    let s = wait_for(&sim, "the watchdog stop", |s| !s.program_running);
    let took = t0.elapsed();
    let why = s.last_stop_reason.unwrap_or_default();
    assert!(why.contains("RTDE input watchdog"), "{why}");
    assert!(
        took >= Duration::from_millis(60) && took < Duration::from_secs(1),
        "watchdog stop {took:?} after the client went silent"
    );
}

/// One row of the measurement: what a client driving the arm at `speed` gets.
struct Row {
    speed: f64,
    /// Emulated seconds per (wall second × speed): 1 = the clock keeps up.
    clock: f64,
    /// RTDE packages the client received per emulated second / 500 Hz.
    rtde: f64,
    steps: usize,
    /// Emulated seconds per step (the same at every speed when the emulation is faithful).
    step_emulated: f64,
    trouble: Option<String>,
}

fn measure(speed: f64, scene: bool, wall: Duration) -> Row {
    let spec = SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    };
    let mut cfg = UrSimConfig {
        unlock_delay_s: 0.3,
        powered: true,
        speed,
        ..UrSimConfig::default()
    };
    let built = scene.then(|| RobotScene::simulator(spec).unwrap());
    if let Some((s, start)) = &built {
        cfg.initial_q = *start;
        cfg.tcp_offset = s.kinematics().tool().translation;
    }
    let sim = UrSim::start(cfg).unwrap();
    if let Some((s, _)) = built {
        sim.set_scene(Box::new(s));
    }
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    if scene {
        robot = robot.with_target_points(Box::new(sim.point_source()));
        let names: Vec<String> = spec
            .task
            .scene_objects()
            .iter()
            .map(|s| (*s).to_owned())
            .collect();
        robot.set_target_objects(&names).unwrap();
    }
    let (t0, p0, w0) = (sim.snapshot().time, robot.packages(), Instant::now());
    let mut steps = 0;
    let mut trouble = None;
    while w0.elapsed() < wall {
        let dy = if (steps / 5) % 2 == 0 { 0.01 } else { -0.01 };
        let obs = match robot.observe() {
            Ok(o) => o,
            Err(e) => {
                trouble = Some(format!("observe: {e}"));
                break;
            }
        };
        let tcp = obs.proprio.tcp;
        let goal = [tcp.position[0], tcp.position[1] + dy, tcp.position[2]];
        let action = Action::new(Pose::new(goal, tcp.orientation).unwrap(), 1.0).unwrap();
        match robot.apply(&action) {
            Ok(r) if r.clamped.is_empty() => steps += 1,
            Ok(r) => {
                trouble = Some(r.clamped.join("; "));
                break;
            }
            Err(e) => {
                trouble = Some(e.to_string());
                break;
            }
        }
    }
    let (t1, p1, w1) = (sim.snapshot().time, robot.packages(), w0.elapsed());
    let emulated = t1 - t0;
    let s = sim.snapshot();
    if !s.program_running {
        let why = s
            .last_stop_reason
            .unwrap_or_else(|| "program stopped".into());
        trouble = Some(match trouble {
            Some(t) => format!("{t} ({why})"),
            None => why,
        });
    }
    Row {
        speed,
        clock: emulated / (w1.as_secs_f64() * speed),
        rtde: (p1 - p0) as f64 / (emulated * 500.0),
        steps,
        step_emulated: emulated / steps.max(1) as f64,
        trouble,
    }
}

/// The measurement behind `MAX_SPEED`: a client driving 1 cm servo steps for 3 s of wall time at
/// each speed — bare arm; with the simulator's scene embedded (target points read every step, as
/// an evaluation does); and the scene with two more threads spinning (a policy's inference
/// keeping both cores busy). Keeping up = clock and RTDE ratios ≥ 0.95 and no fault.
#[test]
#[ignore = "a measurement (~2 min): run it in release, on an otherwise idle host"]
fn measure_how_fast_the_emulator_keeps_up() {
    // SADP_URSIM_MEASURE_SPEEDS=10,20 and SADP_URSIM_MEASURE_S=30: a longer run of a few.
    let speeds: Vec<f64> = std::env::var("SADP_URSIM_MEASURE_SPEEDS")
        .ok()
        .and_then(|v| v.split(',').map(|s| s.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 60.0]);
    let wall = Duration::from_secs_f64(
        std::env::var("SADP_URSIM_MEASURE_S")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3.0),
    );
    println!("case        speed  clock  rtde   steps  emulated s/step  trouble");
    let cases = [
        ("bare", false, 0),
        ("scene", true, 0),
        ("scene+1busy", true, 1),
        ("scene+2busy", true, 2),
    ];
    for (case, scene, busy) in cases {
        for &speed in speeds.iter().filter(|s| **s <= MAX_SPEED) {
            let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let spinners: Vec<_> = (0..busy)
                .map(|_| {
                    let stop = stop.clone();
                    std::thread::spawn(move || {
                        let mut x = 0u64;
                        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                            x = std::hint::black_box(x.wrapping_mul(6364136223846793005) + 1);
                        }
                    })
                })
                .collect();
            let r = measure(speed, scene, wall);
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            spinners.into_iter().for_each(|t| t.join().unwrap());
            println!(
                "{case:<11} {:>5}  {:.3}  {:.3}  {:>5}  {:.3}            {}",
                r.speed,
                r.clock,
                r.rtde,
                r.steps,
                r.step_emulated,
                r.trouble.as_deref().unwrap_or("-")
            );
        }
    }
}
