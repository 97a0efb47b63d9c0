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

    /// The embedded simulator's surface samples of the objects.
    fn points_source(&self) -> &str {
        "truth"
    }

    fn reset_scene(&mut self, scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        let reply = self.request(&format!("reset {} {}", scene.task, scene.seed))?;
        crate::parse_start_reply(&reply)
    }

    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        Some(self)
    }
}

/// The privileged view of the embedded scene (the scripted executor's and the oracle's): each
/// query is one request over the control channel.
impl RemoteScenePoints {
    /// The scene object's axis-aligned bounding box (min, max), base frame.
    pub fn object_aabb(&self, name: &str) -> Result<Option<crate::Aabb>, RobotError> {
        crate::parse_aabb_reply(&self.request(&format!("aabb {name}"))?)
    }
    /// Where to let go of a held object to put it into / onto `name`.
    pub fn drop_point(&self, name: &str) -> Result<Option<[f64; 3]>, RobotError> {
        crate::parse_drop_reply(&self.request(&format!("drop {name}"))?)
    }
    /// The drawer's opening fraction, if the scene has a drawer.
    pub fn drawer_opening(&self) -> Result<Option<f64>, RobotError> {
        crate::parse_fraction_reply(&self.request("drawer")?, "drawer")
    }
    /// Whether the subgoal's completion predicate holds now.
    pub fn primitive_complete(&self, subgoal: &sadp_core::Subgoal) -> Result<bool, RobotError> {
        let line = format!("complete {} {}", subgoal.primitive.name(), subgoal.target);
        crate::parse_complete_reply(&self.request(&line)?)
    }
    /// The scene's fingers' opening (0 closed … 1 open).
    pub fn gripper_opening(&self) -> Result<f64, RobotError> {
        crate::parse_fraction_reply(&self.request("opening")?, "opening")?
            .ok_or_else(|| RobotError::Other("opening reply: none".into()))
    }
}

impl SuccessJudge for RemoteScenePoints {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        crate::parse_success_reply(&self.request("success")?)
    }
    fn subgoal_complete(
        &mut self,
        subgoal: &sadp_core::Subgoal,
    ) -> Result<Option<bool>, RobotError> {
        RemoteScenePoints::primitive_complete(self, subgoal).map(Some)
    }
    fn gripper_opening(&mut self) -> Result<Option<f64>, RobotError> {
        RemoteScenePoints::gripper_opening(self).map(Some)
    }
}
