//! The nine task families of the paper (§IV-A1): six simulated, three real-robot analogues.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::CoreError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskId {
    PutRubbishInBin,
    SlideBlockToTarget,
    MeatOffGrill,
    OpenDrawer,
    CloseDrawer,
    PutItemInDrawer,
    SpongeInPlate,
    ToyInBoxClose,
    ToyInDrawerClose,
}

impl TaskId {
    /// The canonical objects of the task's scene, as plans name them and the simulator builds
    /// them (docs/FORMATS.md): the plan contract's object vocabulary. Their points are the
    /// policy's target points, so each task lists a fixed reference: a drawer's opening is only
    /// visible against its `cabinet` (without it, where "shut" is cannot be seen mid-push).
    pub fn scene_objects(self) -> &'static [&'static str] {
        match self {
            TaskId::PutRubbishInBin => &["rubbish", "bin"],
            TaskId::SlideBlockToTarget => &["block", "target"],
            TaskId::MeatOffGrill => &["meat", "grill"],
            TaskId::OpenDrawer => &["drawer", "handle", "cabinet"],
            TaskId::CloseDrawer => &["drawer", "handle", "cabinet"],
            TaskId::PutItemInDrawer => &["item", "drawer", "handle", "cabinet"],
            TaskId::SpongeInPlate => &["sponge", "plate"],
            TaskId::ToyInBoxClose => &["toy", "box", "lid"],
            TaskId::ToyInDrawerClose => &["toy", "drawer", "handle", "cabinet"],
        }
    }

    pub const ALL: [TaskId; 9] = [
        Self::PutRubbishInBin,
        Self::SlideBlockToTarget,
        Self::MeatOffGrill,
        Self::OpenDrawer,
        Self::CloseDrawer,
        Self::PutItemInDrawer,
        Self::SpongeInPlate,
        Self::ToyInBoxClose,
        Self::ToyInDrawerClose,
    ];

    /// The six tasks the paper evaluates in simulation.
    pub const PAPER_SIM: [TaskId; 6] = [
        Self::PutRubbishInBin,
        Self::SlideBlockToTarget,
        Self::MeatOffGrill,
        Self::OpenDrawer,
        Self::CloseDrawer,
        Self::PutItemInDrawer,
    ];

    /// snake_case name, as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::PutRubbishInBin => "put_rubbish_in_bin",
            Self::SlideBlockToTarget => "slide_block_to_target",
            Self::MeatOffGrill => "meat_off_grill",
            Self::OpenDrawer => "open_drawer",
            Self::CloseDrawer => "close_drawer",
            Self::PutItemInDrawer => "put_item_in_drawer",
            Self::SpongeInPlate => "sponge_in_plate",
            Self::ToyInBoxClose => "toy_in_box_close",
            Self::ToyInDrawerClose => "toy_in_drawer_close",
        }
    }

    /// The canonical instruction of the task family.
    pub fn instruction(self) -> &'static str {
        match self {
            Self::PutRubbishInBin => "put the rubbish in the bin",
            Self::SlideBlockToTarget => "slide the block to the target",
            Self::MeatOffGrill => "take the meat off the grill",
            Self::OpenDrawer => "open the drawer",
            Self::CloseDrawer => "close the drawer",
            Self::PutItemInDrawer => "put the item in the drawer",
            Self::SpongeInPlate => "put the sponge in the plate",
            Self::ToyInBoxClose => "put the toy in the box and close it",
            Self::ToyInDrawerClose => "put the toy in the drawer and close it",
        }
    }

    /// Stable small integer id (the `task_id` tensor of the training set).
    pub fn index(self) -> usize {
        Self::ALL.iter().position(|t| *t == self).unwrap_or(0)
    }
}

impl fmt::Display for TaskId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskId {
    type Err = CoreError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase().replace(['-', ' '], "_");
        let compact = key.replace('_', "");
        Self::ALL
            .into_iter()
            .find(|t| t.name() == key || t.name().replace('_', "") == compact)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|t| t.name()).collect();
                CoreError::field(
                    "task",
                    s,
                    format!("unknown task (expected one of {})", names.join(", ")),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_snake_and_camel_names() {
        assert_eq!(
            "put_rubbish_in_bin".parse::<TaskId>().unwrap(),
            TaskId::PutRubbishInBin
        );
        assert_eq!(
            "PutRubbishInBin".parse::<TaskId>().unwrap(),
            TaskId::PutRubbishInBin
        );
        let err = "fly".parse::<TaskId>().unwrap_err().to_string();
        assert!(err.contains("unknown task"), "{err}");
        for t in TaskId::ALL {
            assert_eq!(t.name().parse::<TaskId>().unwrap(), t);
        }
    }
}
