//! `sadp-ursim`: the UR5e controller emulator (see `sadp_ursim`).
//!
//! Prints one `sadp-ursim listening …` line once every port is bound, then serves until killed.
//! Faults are injected over the control port (`echo protective_stop | nc 127.0.0.1 30005`).

use std::io::Write;
use std::net::IpAddr;
use std::process::ExitCode;

use sadp_robot::SceneSpec;
use sadp_ursim::{RobotScene, UrSim, UrSimConfig};

const HELP: &str = "sadp-ursim: UR5e controller emulator (RTDE, dashboard, script ports)

USAGE: sadp-ursim [OPTIONS]

OPTIONS:
  --bind ADDR            address to listen on (default 127.0.0.1)
  --port-base N          dashboard N, primary N+2, secondary N+3, real-time N+4, RTDE N+5,
                         control N+6 (default 29999: the real UR ports; 0 = free ports)
  --powered              start powered on with brakes released (a real arm boots powered off)
  --unlock-delay S       seconds a protective stop refuses unlocking (default 5)
  --initial-q Q1,..,Q6   joint positions at start, radians (default home pose)
  --tcp-offset X,Y,Z     TCP relative to the flange, metres (default 0,0,0 = flange; with
                         --scene the simulator's gripper, 0,0,0.15)
  --scene TASK           embed the simulator world of TASK (e.g. put_rubbish_in_bin): its
                         objects follow the arm and gripper, observations take its target
                         points; the arm starts at the simulator's start joints
  --seed N               the scene's seed (default 0)
  -h, --help             this text

CONTROL PORT (one command per line): protective_stop | estop | release_estop | drop |
  late <ms> | malformed size|type | dashboard_down | dashboard_up | status | points a,b |
  reset TASK SEED | success";

/// What the command line asks for.
struct Args {
    config: UrSimConfig,
    scene: Option<SceneSpec>,
    tcp_offset_given: bool,
    initial_q_given: bool,
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut cfg = UrSimConfig {
        port_base: Some(29999),
        ..UrSimConfig::default()
    };
    let (mut task, mut seed) = (None, 0u64);
    let (mut tcp_offset_given, mut initial_q_given) = (false, false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{name} needs a value"))
        };
        match a.as_str() {
            "--bind" => {
                let v = value("--bind")?;
                cfg.bind = v
                    .parse::<IpAddr>()
                    .map_err(|_| format!("--bind: {v:?} is not an IP address"))?;
            }
            "--port-base" => {
                let v = value("--port-base")?;
                let n: u16 = v
                    .parse()
                    .map_err(|_| format!("--port-base: {v:?} is not a port number"))?;
                cfg.port_base = (n != 0).then_some(n);
            }
            "--powered" => cfg.powered = true,
            "--unlock-delay" => {
                let v = value("--unlock-delay")?;
                cfg.unlock_delay_s = v
                    .parse::<f64>()
                    .ok()
                    .filter(|s| s.is_finite() && *s >= 0.0)
                    .ok_or_else(|| format!("--unlock-delay: {v:?} is not a number of seconds"))?;
            }
            "--initial-q" => {
                let v = value("--initial-q")?;
                let q: Vec<f64> = v
                    .split(',')
                    .map(|s| s.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("--initial-q: {v:?} is not 6 comma-separated numbers"))?;
                let q: [f64; 6] = q
                    .try_into()
                    .map_err(|_| format!("--initial-q: {v:?} is not 6 comma-separated numbers"))?;
                if q.iter().any(|x| !x.is_finite()) {
                    return Err(format!("--initial-q: {v:?} has a non-finite value"));
                }
                cfg.initial_q = q;
                initial_q_given = true;
            }
            "--tcp-offset" => {
                let v = value("--tcp-offset")?;
                let t: Vec<f64> = v
                    .split(',')
                    .map(|s| s.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("--tcp-offset: {v:?} is not 3 comma-separated numbers"))?;
                let t: [f64; 3] = t
                    .try_into()
                    .map_err(|_| format!("--tcp-offset: {v:?} is not 3 comma-separated numbers"))?;
                if t.iter().any(|x| !x.is_finite() || x.abs() > 1.0) {
                    return Err(format!("--tcp-offset: {v:?} must be finite and within 1 m"));
                }
                cfg.tcp_offset = t;
                tcp_offset_given = true;
            }
            "--scene" => {
                let v = value("--scene")?;
                task = Some(
                    v.parse::<sadp_core::TaskId>()
                        .map_err(|e| format!("--scene: {e}"))?,
                );
            }
            "--seed" => {
                let v = value("--seed")?;
                seed = v
                    .parse()
                    .map_err(|_| format!("--seed: {v:?} is not an unsigned integer"))?;
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    Ok(Args {
        config: cfg,
        scene: task.map(|task| SceneSpec { task, seed }),
        tcp_offset_given,
        initial_q_given,
    })
}

/// Builds the embedded simulator scene and fits the emulator to it: the arm starts at the
/// scene's start joints and the TCP offset is the simulator gripper's (a different explicit
/// `--tcp-offset` would make poses disagree, so it is refused).
fn embed(args: &mut Args) -> Result<Option<RobotScene<sadp_sim::SimRobot>>, String> {
    let Some(spec) = args.scene else {
        return Ok(None);
    };
    let (scene, start) =
        RobotScene::simulator(spec).map_err(|e| format!("--scene {}: {e}", spec.task))?;
    let tool = scene.kinematics().tool().translation;
    if args.tcp_offset_given && args.config.tcp_offset != tool {
        return Err(format!(
            "--tcp-offset {:?} disagrees with the simulator's TCP offset {tool:?} (leave it out \
             with --scene)",
            args.config.tcp_offset
        ));
    }
    args.config.tcp_offset = tool;
    if !args.initial_q_given {
        args.config.initial_q = start;
    }
    Ok(Some(scene))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{HELP}");
        return ExitCode::SUCCESS;
    }
    let mut args = match parse(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sadp-ursim: {e}");
            return ExitCode::from(2);
        }
    };
    let scene = match embed(&mut args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("sadp-ursim: {e}");
            return ExitCode::from(2);
        }
    };
    let sim = match UrSim::start(args.config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("sadp-ursim: {e}");
            return ExitCode::from(1);
        }
    };
    let described = args
        .scene
        .map(|s| format!(" scene {} seed {}", s.task, s.seed))
        .unwrap_or_default();
    if let Some(scene) = scene {
        sim.set_scene(Box::new(scene));
    }
    let p = sim.ports();
    let a = |port| sim.addr(port);
    println!(
        "sadp-ursim listening: dashboard {} primary {} secondary {} realtime {} rtde {} control {}{described}",
        a(p.dashboard),
        a(p.primary),
        a(p.secondary),
        a(p.realtime),
        a(p.rtde),
        a(p.control),
    );
    let _ = std::io::stdout().flush();
    sim.wait();
    ExitCode::SUCCESS
}
