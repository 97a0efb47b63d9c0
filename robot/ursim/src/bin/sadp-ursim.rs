//! `sadp-ursim`: the UR5e controller emulator (see `sadp_ursim`).
//!
//! Prints one `sadp-ursim listening …` line once every port is bound, then serves until killed.
//! Faults are injected over the control port (`echo protective_stop | nc 127.0.0.1 30005`).
//! Every option has an environment variable (`SADP_URSIM_*`, listed by `--help`).

use std::io::Write;
use std::net::IpAddr;
use std::process::ExitCode;

use clap::Parser;

use sadp_robot::SceneSpec;
use sadp_ursim::{RobotScene, UrSim, UrSimConfig};

/// What the control port takes, shown under `--help`.
const CONTROL_HELP: &str =
    "Control port (one command per line): protective_stop | estop | release_estop | drop |
  late <ms> | malformed size|type | dashboard_down | dashboard_up | status | points a,b |
  reset TASK SEED | success";

/// The UR5e controller emulator: RTDE, dashboard and script ports, injected faults, and
/// optionally the simulator's world of a task.
#[derive(Debug, Parser)]
#[command(name = "sadp-ursim", version, after_help = CONTROL_HELP)]
struct Cli {
    /// Address to listen on.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1", env = "SADP_URSIM_BIND",
          value_parser = parse_bind)]
    bind: IpAddr,
    /// Dashboard N, primary N+2, secondary N+3, real-time N+4, RTDE N+5, control N+6, Robotiq
    /// gripper N+7 (29999: the real UR ports, gripper 63352; 0 = free ports).
    #[arg(long, value_name = "N", default_value_t = 29999, env = "SADP_URSIM_PORT_BASE",
          value_parser = parse_port_base)]
    port_base: u16,
    /// Start powered on with brakes released (a real arm boots powered off).
    #[arg(long, env = "SADP_URSIM_POWERED")]
    powered: bool,
    /// Seconds a protective stop refuses unlocking.
    #[arg(long, value_name = "S", default_value_t = 5.0, env = "SADP_URSIM_UNLOCK_DELAY",
          value_parser = parse_unlock_delay)]
    unlock_delay: f64,
    /// Joint positions at start, radians [default: the home pose; with --scene the
    /// simulator's start joints].
    #[arg(long, value_name = "Q1,..,Q6", allow_hyphen_values = true,
          env = "SADP_URSIM_INITIAL_Q", value_parser = parse_initial_q)]
    initial_q: Option<[f64; 6]>,
    /// TCP relative to the flange, metres [default: 0,0,0 = the flange; with --scene the
    /// simulator's gripper, 0,0,0.15].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true,
          env = "SADP_URSIM_TCP_OFFSET", value_parser = parse_tcp_offset)]
    tcp_offset: Option<[f64; 3]>,
    /// Embed the simulator world of TASK: its objects follow the arm and gripper, observations
    /// take its target points; the arm starts at the simulator's start joints.
    #[arg(long, value_name = "TASK", env = "SADP_URSIM_SCENE", value_parser = parse_scene)]
    scene: Option<sadp_core::TaskId>,
    /// The scene's seed.
    #[arg(long, value_name = "N", default_value_t = 0, env = "SADP_URSIM_SEED")]
    seed: u64,
    /// Run the controller X times faster than real time (1 to 20): emulated cycles per 2 ms of
    /// wall time. Everything the controller times speeds up with it; 1 keeps the real RTDE
    /// timing.
    #[arg(long, value_name = "X", default_value_t = 1.0, env = "SADP_URSIM_SPEED",
          value_parser = parse_speed)]
    speed: f64,
}

fn parse_bind(v: &str) -> Result<IpAddr, String> {
    v.parse::<IpAddr>()
        .map_err(|_| format!("{v:?} is not an IP address"))
}

fn parse_port_base(v: &str) -> Result<u16, String> {
    v.parse().map_err(|_| format!("{v:?} is not a port number"))
}

fn parse_unlock_delay(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s >= 0.0)
        .ok_or_else(|| format!("{v:?} is not a number of seconds"))
}

fn parse_speed(v: &str) -> Result<f64, String> {
    let max = sadp_ursim::MAX_SPEED;
    v.parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && (1.0..=max).contains(s))
        .ok_or_else(|| format!("{v:?} is not a speed from 1 to {max}"))
}

/// `N` comma-separated finite numbers.
fn numbers<const N: usize>(v: &str) -> Result<[f64; N], String> {
    let bad = || format!("{v:?} is not {N} comma-separated numbers");
    let xs: Vec<f64> = v
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let xs: [f64; N] = xs.try_into().map_err(|_| bad())?;
    if xs.iter().any(|x| !x.is_finite()) {
        return Err(format!("{v:?} has a non-finite value"));
    }
    Ok(xs)
}

fn parse_initial_q(v: &str) -> Result<[f64; 6], String> {
    numbers::<6>(v)
}

fn parse_tcp_offset(v: &str) -> Result<[f64; 3], String> {
    let t = numbers::<3>(v)?;
    if t.iter().any(|x| x.abs() > 1.0) {
        return Err(format!("{v:?} must be within 1 m"));
    }
    Ok(t)
}

fn parse_scene(v: &str) -> Result<sadp_core::TaskId, String> {
    v.parse::<sadp_core::TaskId>().map_err(|e| e.to_string())
}

/// What the command line asks for.
struct Args {
    config: UrSimConfig,
    scene: Option<SceneSpec>,
    tcp_offset_given: bool,
    initial_q_given: bool,
}

impl From<Cli> for Args {
    fn from(cli: Cli) -> Self {
        let defaults = UrSimConfig::default();
        let config = UrSimConfig {
            bind: cli.bind,
            port_base: (cli.port_base != 0).then_some(cli.port_base),
            powered: cli.powered,
            unlock_delay_s: cli.unlock_delay,
            initial_q: cli.initial_q.unwrap_or(defaults.initial_q),
            tcp_offset: cli.tcp_offset.unwrap_or(defaults.tcp_offset),
            speed: cli.speed,
            ..defaults
        };
        Args {
            config,
            scene: cli.scene.map(|task| SceneSpec {
                task,
                seed: cli.seed,
            }),
            tcp_offset_given: cli.tcp_offset.is_some(),
            initial_q_given: cli.initial_q.is_some(),
        }
    }
}

/// The command line; a bad argument is one line naming it (exit 2), `--help` and `--version`
/// print and exit 0.
fn parse() -> Args {
    match Cli::try_parse() {
        Ok(cli) => cli.into(),
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or_default();
            eprintln!("sadp-ursim: {}", first.trim_start_matches("error: "));
            std::process::exit(2);
        }
    }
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
    let mut args = parse();
    let scene = match embed(&mut args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("sadp-ursim: {e}");
            return ExitCode::from(2);
        }
    };
    let speed = args.config.speed;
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
    let described = if speed == 1.0 {
        described
    } else {
        format!("{described} speed {speed}")
    };
    if let Some(scene) = scene {
        sim.set_scene(Box::new(scene));
    }
    let p = sim.ports();
    let a = |port| sim.addr(port);
    println!(
        "sadp-ursim listening: dashboard {} primary {} secondary {} realtime {} rtde {} control {} gripper {}{described}",
        a(p.dashboard),
        a(p.primary),
        a(p.secondary),
        a(p.realtime),
        a(p.rtde),
        a(p.control),
        a(p.gripper),
    );
    let _ = std::io::stdout().flush();
    sim.wait();
    ExitCode::SUCCESS
}
