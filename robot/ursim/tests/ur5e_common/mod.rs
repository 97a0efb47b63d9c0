//! Shared helpers for the UR5e tests: an emulator on free ports and a client config for it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure
#![allow(dead_code)]

use std::time::{Duration, Instant};

use sadp_ur5e::{Ur5eConfig, Ur5ePorts};
use sadp_ursim::{UrSim, UrSimConfig, UrSimSnapshot};

/// An emulator on free loopback ports, booted powered off (the client powers it up).
pub(crate) fn sim() -> UrSim {
    UrSim::start(UrSimConfig {
        unlock_delay_s: 0.3,
        ..UrSimConfig::default()
    })
    .expect("emulator starts on free ports")
}

/// A client config pointing at `sim`.
pub(crate) fn config(sim: &UrSim) -> Ur5eConfig {
    let p = sim.ports();
    Ur5eConfig {
        ports: Ur5ePorts {
            dashboard: p.dashboard,
            script: p.realtime,
            rtde: p.rtde,
            gripper: p.gripper,
        },
        home_q: None,
        // The emulator boots powered off, as a real arm does: these tests let the client power
        // it on (the workstation's default is to refuse; `SADP_UR_POWER_ON=1`).
        power_on: true,
        // Tests share 2 cores with builds: allow a slow host before calling packages late.
        late_after: Duration::from_millis(250),
        ..Ur5eConfig::default()
    }
}

/// Polls the emulator (its state changes at 500 Hz) until `f` holds or 5 s pass.
pub(crate) fn wait_for(
    sim: &UrSim,
    what: &str,
    f: impl Fn(&UrSimSnapshot) -> bool,
) -> UrSimSnapshot {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let s = sim.snapshot();
        if f(&s) {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}: {s:?}"
        );
        std::thread::yield_now();
    }
}

/// Distance between the positions of two `[x, y, z, …]` poses.
pub(crate) fn dist(a: &[f64], b: &[f64]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}
