//! Injected time (copper-rs style): the simulator, the rollout loop and the TUI take a clock so
//! headless replays and tests step it by hand and never sleep.

use std::sync::Mutex;
use std::time::Instant;

/// A source of time in seconds since an arbitrary, fixed origin.
pub trait Clock: Send + Sync {
    fn now(&self) -> f64;
}

/// Wall-clock time since the clock was made.
#[derive(Debug)]
pub struct SystemClock {
    origin: Instant,
}

impl SystemClock {
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
}

/// A clock advanced by hand (headless scripts, tests).
#[derive(Debug, Default)]
pub struct SteppedClock {
    now: Mutex<f64>,
}

impl SteppedClock {
    pub fn new(start: f64) -> Self {
        Self {
            now: Mutex::new(start),
        }
    }

    /// Advances the clock by `dt` seconds.
    pub fn advance(&self, dt: f64) {
        let mut now = self.now.lock().unwrap_or_else(|e| e.into_inner());
        *now += dt;
    }
}

impl Clock for SteppedClock {
    fn now(&self) -> f64 {
        *self.now.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stepped_clock_only_moves_when_advanced() {
        let c = SteppedClock::new(1.0);
        assert_eq!(c.now(), 1.0);
        c.advance(0.5);
        assert_eq!(c.now(), 1.5);
    }
}
