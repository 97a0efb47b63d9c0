//! Measures, against an in-process `sadp-ursim` on loopback: the RTDE round trip at 500 Hz (an
//! input register written → the first output package that reports it), the command round trip
//! through the servo program, and the servo tracking error of a 9 cm servo move.
//!
//! `cargo run --release -p sadp-ursim --example ursim_latency`

use std::time::{Duration, Instant};

use sadp_core::{Action, Pose};
use sadp_robot::Robot;
use sadp_ur5e::fields::Value;
use sadp_ur5e::{RtdeClient, RtdeEvent, Ur5eConfig, Ur5ePorts, Ur5eRobot};
use sadp_ursim::{UrSim, UrSimConfig};

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sim = UrSim::start(UrSimConfig::default())?;
    let p = sim.ports();

    // 1. Raw RTDE round trip.
    let mut c = RtdeClient::connect(sim.addr(p.rtde), Duration::from_secs(2))?;
    c.negotiate_protocol_version()?;
    c.setup_outputs(&["timestamp", "input_int_register_40"], 500.0)?;
    let input = c.setup_inputs(&["input_int_register_40"])?;
    c.start()?;
    let mut rtts = Vec::new();
    for k in 1..=2000i32 {
        let t0 = Instant::now();
        c.send_inputs(&input, &[Value::Int32(k)])?;
        loop {
            if let RtdeEvent::Data(d) = c.receive()?
                && d.values[1] == Value::Int32(k)
            {
                break;
            }
        }
        rtts.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    c.close();
    let n = rtts.len();
    let mean = rtts.iter().sum::<f64>() / n as f64;
    println!(
        "RTDE round trip (500 Hz, loopback, {n} samples): mean {mean:.3} ms, p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        percentile(&mut rtts, 0.5),
        percentile(&mut rtts, 0.99),
        percentile(&mut rtts, 1.0)
    );

    // 2. Command round trip through the servo program, and servo tracking.
    let mut robot = Ur5eRobot::connect(Ur5eConfig {
        ports: Ur5ePorts {
            dashboard: p.dashboard,
            script: p.realtime,
            rtde: p.rtde,
            gripper: p.gripper,
        },
        home_q: None,
        // The emulator boots powered off; 9 cm servo moves (above the default step limit).
        power_on: true,
        max_step: 0.1,
        ..Ur5eConfig::default()
    })?;
    let mut worst = 0.0f64;
    for i in 0..10 {
        let tcp = robot.observe()?.proprio.tcp;
        let d = if i % 2 == 0 { 0.09 } else { -0.09 };
        let goal = [tcp.position[0], tcp.position[1] + d, tcp.position[2]];
        robot.apply(&Action::new(Pose::new(goal, tcp.orientation)?, 1.0)?)?;
        let end = robot.observe()?.proprio.tcp.position;
        let e = (0..3)
            .map(|k| (end[k] - goal[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(e);
    }
    let mut cmd = robot
        .round_trips()
        .iter()
        .map(|s| s * 1e3)
        .collect::<Vec<_>>();
    if !cmd.is_empty() {
        println!(
            "command → program acknowledgement ({} samples): p50 {:.3} ms, max {:.3} ms",
            cmd.len(),
            percentile(&mut cmd, 0.5),
            percentile(&mut cmd, 1.0)
        );
    }
    let (mean, max) = robot.tracking_error();
    println!(
        "servo tracking (10 moves of 9 cm at 0.25 m/s, lookahead 0.1 s, gain 300): mean {:.2} mm, max {:.2} mm; final error worst {:.3} mm",
        mean * 1e3,
        max * 1e3,
        worst * 1e3
    );
    Ok(())
}
