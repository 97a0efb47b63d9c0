//! `sadp-labels`: the label editor — invertible boundary edits of a [`sadp_core::LabelSet`] with
//! undo / redo, and quick marking during playback. No plotting, no I/O: the TUI's panes draw it.
//!
//! - [`Edit`] / [`Editor`]: an edit that would make an invalid set is refused and changes nothing.
//! - [`QuickMark`]: MimicGen-style marking of subgoal ends during playback.

mod edit;
mod editor;
mod error;
mod mark;

pub use edit::{Applied, Edit, snap_target};
pub use editor::{Editor, SaveRequest};
pub use error::EditError;
pub use mark::QuickMark;
