//! [`Ur5eStop`]: the UR5e's stop path, taken by any thread without waiting for the robot's
//! current call. Two ways, both at once:
//! - a flag every wait of the driver checks and the RTDE link turns into the servo program's
//!   stop mode on its next cycle (2 ms; the program interrupts a moveJ / moveL for it);
//! - a dashboard `stop` on the handle's own connection (not the robot's), which stops the
//!   program on the controller whatever the link is doing; only its `Stopped` reply confirms.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use sadp_robot::{RobotError, StopHandle};

use super::dashboard::DashboardClient;

/// Stops the arm from any thread (see the module docs).
#[derive(Debug)]
pub struct Ur5eStop {
    halted: Arc<AtomicBool>,
    addr: SocketAddr,
    timeout: Duration,
    /// The handle's own dashboard connection, opened at connect and again after a failure.
    dashboard: Mutex<Option<DashboardClient>>,
}

impl Ur5eStop {
    /// A stop path to the dashboard at `addr`; `timeout` bounds each connect and reply.
    pub(crate) fn new(addr: SocketAddr, timeout: Duration) -> Self {
        Self {
            halted: Arc::new(AtomicBool::new(false)),
            addr,
            timeout,
            dashboard: Mutex::new(DashboardClient::connect(addr, timeout).ok()),
        }
    }

    /// The flag the link and the driver's waits read.
    pub(crate) fn flag(&self) -> Arc<AtomicBool> {
        self.halted.clone()
    }

    /// Lifts the stop (recovery, on the operator's request).
    pub(crate) fn clear(&self) {
        self.halted.store(false, Ordering::SeqCst);
    }

    fn dashboard_stop(&self) -> Result<(), String> {
        let mut slot = self.dashboard.lock().unwrap_or_else(|e| e.into_inner());
        let mut last = String::new();
        // The open connection first, then one fresh connection (the old one may have died).
        for _ in 0..2 {
            if slot.is_none() {
                match DashboardClient::connect(self.addr, self.timeout) {
                    Ok(c) => *slot = Some(c),
                    Err(e) => {
                        last = e.to_string();
                        continue;
                    }
                }
            }
            if let Some(c) = slot.as_mut() {
                match c.stop() {
                    Ok(()) => return Ok(()),
                    Err(e) => {
                        last = e.to_string();
                        *slot = None;
                    }
                }
            }
        }
        Err(last)
    }
}

impl StopHandle for Ur5eStop {
    fn stop(&self) -> Result<(), RobotError> {
        self.halted.store(true, Ordering::SeqCst);
        self.dashboard_stop().map_err(|why| {
            RobotError::Fault(format!(
                "stop NOT confirmed by the controller ({why}); the servo program was told to \
                 stop over RTDE, but check the arm and use the pendant's e-stop"
            ))
        })
    }

    fn is_stopped(&self) -> bool {
        self.halted.load(Ordering::SeqCst)
    }
}
