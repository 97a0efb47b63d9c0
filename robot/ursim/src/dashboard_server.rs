//! The emulator's dashboard server (29999, one line per command) and its fault-injection control
//! channel (port base + 6: `protective_stop`, `estop`, `release_estop`, `drop`, `late <ms>`,
//! `malformed size|type`, `status`, and the embedded scene's `points a,b`, `reset TASK SEED`,
//! `success`: see `scene_wire`).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use super::state::{robot_mode, safety_mode};
use super::{Fault, Shared, lock};

pub(super) fn spawn(l: TcpListener, shared: Arc<Shared>) -> std::thread::JoinHandle<()> {
    super::accept_loop(l, shared, serve_dashboard)
}

pub(super) fn spawn_control(l: TcpListener, shared: Arc<Shared>) -> std::thread::JoinHandle<()> {
    super::accept_loop(l, shared, serve_control)
}

/// The longest command line accepted on the dashboard and control ports; a longer one is
/// answered `error line longer than … bytes` and its connection closed.
pub(crate) const MAX_LINE: usize = 4096;

/// Reads lines until shutdown or EOF, answering each with `answer` (None closes).
fn line_loop(
    stream: TcpStream,
    shared: &Shared,
    welcome: Option<&str>,
    answer: impl Fn(&str) -> Option<String>,
) {
    let id = shared.register(&stream);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let Ok(mut w) = stream.try_clone() else {
        return;
    };
    if let Some(msg) = welcome
        && w.write_all(format!("{msg}\n").as_bytes()).is_err()
    {
        shared.unregister(id);
        return;
    }
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    while !shared.shutdown.load(std::sync::atomic::Ordering::SeqCst) {
        let room = (MAX_LINE + 1).saturating_sub(line.len()) as u64;
        let read = reader.by_ref().take(room).read_line(&mut line);
        if line.len() > MAX_LINE && !line.ends_with('\n') {
            let _ = w.write_all(format!("error line longer than {MAX_LINE} bytes\n").as_bytes());
            break;
        }
        match read {
            Ok(0) => break,
            Ok(_) if !line.ends_with('\n') => {}
            Ok(_) => {
                let cmd = line.trim().to_owned();
                line.clear();
                if cmd.is_empty() {
                    continue;
                }
                match answer(&cmd) {
                    Some(reply) => {
                        if w.write_all(format!("{reply}\n").as_bytes()).is_err() {
                            break;
                        }
                    }
                    None => {
                        let _ = w.write_all(b"Disconnected\n");
                        break;
                    }
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => break,
        }
    }
    shared.unregister(id);
}

fn mode_name(m: i32) -> &'static str {
    match m {
        -1 => "NO_CONTROLLER",
        0 => "DISCONNECTED",
        1 => "CONFIRM_SAFETY",
        2 => "BOOTING",
        3 => "POWER_OFF",
        4 => "POWER_ON",
        5 => "IDLE",
        6 => "BACKDRIVE",
        7 => "RUNNING",
        _ => "UNKNOWN",
    }
}

fn safety_name(m: i32) -> &'static str {
    match m {
        1 => "NORMAL",
        2 => "REDUCED",
        3 => "PROTECTIVE_STOP",
        4 => "RECOVERY",
        5 => "SAFEGUARD_STOP",
        6 => "SYSTEM_EMERGENCY_STOP",
        7 => "ROBOT_EMERGENCY_STOP",
        8 => "VIOLATION",
        9 => "FAULT",
        _ => "UNKNOWN",
    }
}

fn serve_dashboard(stream: TcpStream, shared: Arc<Shared>) {
    if shared.dashboard_down.load(Ordering::SeqCst) {
        return;
    }
    let welcome = "Connected: Universal Robots Dashboard Server";
    line_loop(stream, &shared, Some(welcome), |cmd| {
        dashboard(&shared, cmd)
    })
}

/// One dashboard command → its reply (URCL's `dashboard_client_implementation_g5` texts).
fn dashboard(shared: &Shared, cmd: &str) -> Option<String> {
    if shared.dashboard_down.load(Ordering::SeqCst) {
        return None;
    }
    let lower = cmd.to_ascii_lowercase();
    let [major, minor, bugfix, build] = shared.version;
    let reply = match lower.as_str() {
        "quit" => return None,
        "power on" => {
            let mut c = lock(&shared.ctl);
            if c.estop_pressed {
                "Powering on failed: emergency stop is pressed".to_owned()
            } else {
                if c.robot_mode < robot_mode::IDLE {
                    c.robot_mode = robot_mode::IDLE;
                }
                "Powering on".to_owned()
            }
        }
        "power off" => {
            let mut c = lock(&shared.ctl);
            c.stop_program("powered off from the dashboard");
            c.robot_mode = robot_mode::POWER_OFF;
            "Powering off".to_owned()
        }
        "brake release" => {
            let mut c = lock(&shared.ctl);
            if c.robot_mode == robot_mode::IDLE || c.robot_mode == 4 {
                c.robot_mode = robot_mode::RUNNING;
                "Brake releasing".to_owned()
            } else if c.robot_mode == robot_mode::RUNNING {
                "Brake releasing".to_owned()
            } else {
                "Brake release failed: robot is powered off".to_owned()
            }
        }
        "play" => match lock(&shared.last_text).clone() {
            Some(text) => match shared.load_program(&text) {
                Ok(_) => "Starting program".to_owned(),
                Err(e) => format!("Failed to execute: play ({e})"),
            },
            None => "Failed to execute: play (no program loaded)".to_owned(),
        },
        "stop" => {
            lock(&shared.ctl).stop_program("stopped from the dashboard");
            "Stopped".to_owned()
        }
        "pause" => {
            lock(&shared.ctl).stop_program("paused from the dashboard");
            "Pausing program".to_owned()
        }
        "robotmode" => format!("Robotmode: {}", mode_name(lock(&shared.ctl).robot_mode)),
        "safetymode" => format!("Safetymode: {}", safety_name(lock(&shared.ctl).safety_mode)),
        "safetystatus" => format!(
            "Safetystatus: {}",
            safety_name(lock(&shared.ctl).safety_mode)
        ),
        "unlock protective stop" => {
            let mut c = lock(&shared.ctl);
            match c.protective_stop_at {
                Some(t) if c.safety_mode == safety_mode::PROTECTIVE_STOP => {
                    if c.time - t < c.unlock_delay {
                        format!(
                            "Cannot unlock protective stop until {}s after occurrence. \
                             Always inspect cause of protective stop before unlocking",
                            c.unlock_delay
                        )
                    } else {
                        c.safety_mode = safety_mode::NORMAL;
                        c.protective_stop_at = None;
                        "Protective stop releasing".to_owned()
                    }
                }
                _ => "Protective stop releasing".to_owned(),
            }
        }
        "close safety popup" => "closing safety popup".to_owned(),
        "close popup" => "closing popup".to_owned(),
        "is in remote control" => "true".to_owned(),
        "polyscopeversion" => {
            format!("URSoftware {major}.{minor}.{bugfix}.{build} (sadp-ursim)")
        }
        "version" => format!("{major}.{minor}.{bugfix}.{build}"),
        "get serial number" => "20255500001".to_owned(),
        "get robot model" => "UR5".to_owned(),
        "running" => format!("Program running: {}", lock(&shared.ctl).program_running),
        "programstate" => {
            let running = lock(&shared.ctl).program_running;
            let name = lock(&shared.program)
                .as_ref()
                .map_or("<unnamed>".to_owned(), |l| l.name.clone());
            format!("{} {name}", if running { "PLAYING" } else { "STOPPED" })
        }
        "get loaded program" => match lock(&shared.program).as_ref() {
            Some(l) => format!("Loaded program: {}", l.name),
            None => "No program loaded".to_owned(),
        },
        "isprogramsaved" => "true".to_owned(),
        "restart safety" => {
            let mut c = lock(&shared.ctl);
            c.safety_mode = safety_mode::NORMAL;
            c.robot_mode = robot_mode::POWER_OFF;
            "Restarting safety".to_owned()
        }
        l if l.starts_with("load ") => format!("Loading program: {}", &cmd[5..]),
        l if l.starts_with("popup ") => "showing popup".to_owned(),
        _ => format!("could not understand: '{cmd}'"),
    };
    Some(reply)
}

fn serve_control(stream: TcpStream, shared: Arc<Shared>) {
    line_loop(stream, &shared, None, |cmd| {
        if cmd == "status" {
            let s = super::snapshot(&shared);
            return Some(format!(
                "time={:.3} robot_mode={} safety_mode={} program_running={} program={} \
                 rtde_clients={} q={:?} last_stop={:?}",
                s.time,
                s.robot_mode,
                s.safety_mode,
                s.program_running,
                s.program.as_deref().unwrap_or("-"),
                s.rtde_clients,
                s.q,
                s.last_stop_reason.as_deref().unwrap_or("-")
            ));
        }
        if let Some(reply) = super::scene_wire::reply(&shared, cmd) {
            return Some(reply);
        }
        Some(match Fault::parse(cmd) {
            Ok(f) => {
                super::inject(&shared, f);
                format!("ok {cmd}")
            }
            Err(e) => format!("error {e}"),
        })
    })
}
