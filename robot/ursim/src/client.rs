//! The client side of the emulator's control channel: [`RemoteScenePoints`] reads the embedded
//! scene of a `sadp-ursim` in another process (target points, resets, the task judge). Used by
//! `sadp-tui --robot ur5e` with `SADP_UR_POINTS=ursim` and by `eval --robot ur5e`.

use std::net::SocketAddr;
use std::time::Duration;

use sadp_robot::{RobotError, SceneSpec, SuccessJudge, TargetPointSource};

/// The embedded scene of a `sadp-ursim` in another process, over its control channel (port
/// base plus 6; protocol in [`crate::parse_scene`] and the `parse_*_reply` functions): target points (`points a,b`),
/// resets (`reset TASK SEED` → the start joints) and the task judge (`success`).
#[derive(Debug, Clone)]
pub struct RemoteScenePoints {
    addr: SocketAddr,
    timeout: Duration,
}

impl RemoteScenePoints {
    /// Points from the control channel at `addr` (port base + 6).
    pub fn new(addr: SocketAddr, timeout: Duration) -> Self {
        Self { addr, timeout }
    }

    /// One request line, one reply line.
    fn request(&self, line: &str) -> Result<String, RobotError> {
        use std::io::{BufRead, BufReader, Write};
        let io = |e: std::io::Error| RobotError::Connection {
            endpoint: format!("sadp-ursim control channel {}", self.addr),
            reason: e.to_string(),
        };
        let mut s = std::net::TcpStream::connect_timeout(&self.addr, self.timeout).map_err(io)?;
        s.set_read_timeout(Some(self.timeout)).map_err(io)?;
        s.write_all(format!("{line}\n").as_bytes()).map_err(io)?;
        let mut reply = String::new();
        BufReader::new(s).read_line(&mut reply).map_err(io)?;
        if reply.is_empty() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                format!("no reply to {line:?}"),
            )));
        }
        Ok(reply)
    }
}

impl TargetPointSource for RemoteScenePoints {
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        let reply = self.request(&format!("points {}", objects.join(",")))?;
        crate::parse_points_reply(&reply)
    }

    fn reset_scene(&mut self, scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        let reply = self.request(&format!("reset {} {}", scene.task, scene.seed))?;
        crate::parse_start_reply(&reply)
    }

    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        Some(self)
    }
}

impl SuccessJudge for RemoteScenePoints {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        crate::parse_success_reply(&self.request("success")?)
    }
}
