//! [`ReplayCamera`]: a recorded sequence behind the [`Camera`] trait, for tests and replayed
//! rollouts.

use std::path::Path;
use std::sync::Arc;

use sadp_core::Clock;

use super::PerceptionError;
use super::sequence::{RecordedSequence, read_sequence};
use sadp_robot::RobotError;
use sadp_robot::camera::{Camera, CameraFrame};

/// How recorded frames are handed out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Playback {
    /// As recorded: the first capture anchors the recording's start to the clock, each capture
    /// returns the newest frame recorded at or before the elapsed time, stamped with its
    /// recorded time on that clock. A gap in the recording (dropped frames) hands out an old
    /// frame, which the target-point source refuses as stale; past the end the last frame
    /// keeps ageing.
    Realtime,
    /// One frame per capture, stamped with the clock's time of the capture (a replayed rollout
    /// whose steps take longer than the recording's frame period); after the last frame it
    /// starts again when `looped`, else captures fail with "sequence ended".
    PerCapture { looped: bool },
}

/// Frames replayed from a recorded sequence file.
pub struct ReplayCamera {
    name: String,
    sequence: RecordedSequence,
    playback: Playback,
    clock: Arc<dyn Clock>,
    next: usize,
    anchor: Option<f64>,
}

impl std::fmt::Debug for ReplayCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplayCamera")
            .field("name", &self.name)
            .field("frames", &self.sequence.frames.len())
            .field("playback", &self.playback)
            .finish_non_exhaustive()
    }
}

impl ReplayCamera {
    /// Opens a sequence file (see [`super::SequenceWriter`]); an empty one is an error.
    pub fn open(
        path: &Path,
        playback: Playback,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, PerceptionError> {
        let sequence = read_sequence(path)?;
        Self::from_sequence(path.display().to_string(), sequence, playback, clock)
    }

    /// Replays frames already in memory; `name` appears in errors.
    pub fn from_sequence(
        name: String,
        sequence: RecordedSequence,
        playback: Playback,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, PerceptionError> {
        if sequence.frames.is_empty() {
            return Err(PerceptionError::Format {
                path: name,
                reason: "the sequence holds no frames".into(),
            });
        }
        Ok(Self {
            name,
            sequence,
            playback,
            clock,
            next: 0,
            anchor: None,
        })
    }

    /// Number of recorded frames.
    pub fn len(&self) -> usize {
        self.sequence.frames.len()
    }

    /// Always false: an empty sequence cannot be opened.
    pub fn is_empty(&self) -> bool {
        self.sequence.frames.is_empty()
    }
}

impl Camera for ReplayCamera {
    fn capture(&mut self) -> Result<CameraFrame, RobotError> {
        let frames = &self.sequence.frames;
        let now = self.clock.now();
        match self.playback {
            Playback::Realtime => {
                let t0 = frames[0].t;
                let anchor = *self.anchor.get_or_insert(now - t0);
                let elapsed = now - anchor;
                let i = frames.partition_point(|f| f.t <= elapsed).saturating_sub(1);
                let mut f = frames[i].clone();
                f.t += anchor;
                Ok(f)
            }
            Playback::PerCapture { looped } => {
                if self.next >= frames.len() {
                    if !looped {
                        return Err(PerceptionError::SequenceEnded(self.name.clone()).into());
                    }
                    self.next = 0;
                }
                let mut f = frames[self.next].clone();
                self.next += 1;
                f.t = now;
                Ok(f)
            }
        }
    }

    fn serial(&self) -> Option<String> {
        Some(self.sequence.serial.clone())
    }
}
