//! Acceptance per scene: a hand-written waypoint sequence completes the task (success only at the
//! end); a wrong sequence leaves it false.
#![allow(clippy::unwrap_used)]

mod sim_common;

use sadp_core::TaskId;
use sim_common::Script;

const SEEDS: [u64; 3] = [1, 2, 3];

fn carry_to(s: &mut Script, drop: [f64; 3], height: f64) {
    s.go([drop[0], drop[1], height]);
}

#[test]
fn put_rubbish_in_bin() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::PutRubbishInBin, seed);
        assert!(!s.success());
        s.pick("rubbish", 0.0, 0.25);
        let drop = s.sim.drop_point("bin").unwrap();
        carry_to(&mut s, drop, drop[2] + 0.1);
        assert!(!s.success(), "success before release");
        s.grip(1.0);
        s.wait(10);
        assert!(
            s.success(),
            "seed {seed}: rubbish at {:?}",
            s.pos("rubbish")
        );
        // It landed inside the bin (below the rim, within the walls).
        let (lo, hi) = s.sim.object_aabb("bin").unwrap();
        let r = s.pos("rubbish");
        assert!(r[2] < hi[2] && r[0] > lo[0] && r[0] < hi[0], "{r:?}");
    }
}

#[test]
fn rubbish_released_above_the_table_is_no_success() {
    let mut s = Script::new(TaskId::PutRubbishInBin, 1);
    s.pick("rubbish", 0.0, 0.25);
    s.rel([0.0, -0.1, 0.0]);
    s.grip(1.0);
    s.wait(10);
    assert!(!s.success());
}

fn push_block(s: &mut Script, fraction: f64) {
    let b = s.pos("block");
    let t = s.pos("target");
    s.grip(0.0);
    s.go([b[0], b[1] - 0.07, 0.12]);
    s.go([b[0], b[1] - 0.07, 0.02]);
    let end = b[1] + (t[1] - b[1]) * fraction - 0.037;
    s.go([b[0], end, 0.02]);
    s.rel([0.0, -0.05, 0.0]);
    s.rel([0.0, 0.0, 0.1]);
}

#[test]
fn slide_block_to_target() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::SlideBlockToTarget, seed);
        let b0 = s.pos("block");
        assert!(!s.success());
        push_block(&mut s, 1.0);
        s.wait(3);
        let b = s.pos("block");
        assert!(b[1] - b0[1] > 0.1, "the pushed block slid: {b0:?} -> {b:?}");
        assert!(
            s.success(),
            "seed {seed}: block {b:?} target {:?}",
            s.pos("target")
        );
    }
}

#[test]
fn block_pushed_half_way_is_no_success() {
    let mut s = Script::new(TaskId::SlideBlockToTarget, 1);
    push_block(&mut s, 0.4);
    assert!(!s.success());
}

#[test]
fn meat_off_grill() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::MeatOffGrill, seed);
        assert!(!s.success());
        s.pick("meat", 0.0, 0.2);
        let g = s.pos("grill");
        s.go([g[0], g[1] - 0.2, 0.2]);
        s.go([g[0], g[1] - 0.2, 0.03]);
        assert!(!s.success(), "held meat is not yet off the grill");
        s.grip(1.0);
        s.rel([0.0, 0.0, 0.1]);
        s.wait(5);
        assert!(s.success(), "seed {seed}: meat {:?}", s.pos("meat"));
    }
}

#[test]
fn meat_put_back_on_grill_is_no_success() {
    let mut s = Script::new(TaskId::MeatOffGrill, 2);
    s.pick("meat", 0.0, 0.2);
    s.rel([0.0, 0.0, -0.09]);
    s.grip(1.0);
    s.rel([0.0, 0.0, 0.1]);
    s.wait(5);
    assert!(!s.success());
}

fn open_drawer(s: &mut Script) {
    let h = s.pos("handle");
    s.go([h[0], h[1], h[2] + 0.12]);
    s.go(h);
    s.grip(0.0);
    assert_eq!(s.sim.grasped_object(), Some("handle"));
    s.go([h[0] - 0.185, h[1], h[2]]);
    s.grip(1.0);
    s.rel([0.0, 0.0, 0.12]);
}

#[test]
fn open_drawer_by_its_handle() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::OpenDrawer, seed);
        assert!(!s.success());
        assert_eq!(s.sim.drawer_opening(), Some(0.0));
        open_drawer(&mut s);
        assert!(s.sim.drawer_opening().unwrap() > 0.95);
        assert!(s.success(), "seed {seed}");
    }
}

#[test]
fn drawer_does_not_open_without_a_grasp() {
    let mut s = Script::new(TaskId::OpenDrawer, 1);
    let h = s.pos("handle");
    s.go([h[0], h[1], h[2] + 0.12]);
    s.go(h);
    // The gripper stays open: moving back does not pull the drawer.
    s.go([h[0] - 0.185, h[1], h[2]]);
    assert_eq!(s.sim.drawer_opening(), Some(0.0));
    assert!(!s.success());
}

fn push_drawer_shut(s: &mut Script, fraction: f64) {
    let d = s.pos("drawer");
    let front = d[0] - 0.12; // outer face of the open drawer's front plate
    let y = d[1] + 0.07;
    s.go([front - 0.04, y, 0.2]);
    s.go([front - 0.04, y, 0.06]);
    let travel = s.sim.drawer_opening().unwrap() * 0.18;
    s.go([front - 0.012 + travel * fraction + 0.004, y, 0.06]);
    s.rel([-0.06, 0.0, 0.0]);
    s.rel([0.0, 0.0, 0.12]);
}

#[test]
fn close_drawer_by_pushing() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::CloseDrawer, seed);
        assert!(!s.success());
        assert_eq!(s.sim.drawer_opening(), Some(1.0));
        s.grip(0.0);
        push_drawer_shut(&mut s, 1.0);
        assert!(s.success(), "seed {seed}: {:?}", s.sim.drawer_opening());
    }
}

#[test]
fn drawer_pushed_half_way_is_no_success() {
    let mut s = Script::new(TaskId::CloseDrawer, 1);
    s.grip(0.0);
    push_drawer_shut(&mut s, 0.5);
    let f = s.sim.drawer_opening().unwrap();
    assert!(f > 0.3 && f < 0.7, "{f}");
    assert!(!s.success());
}

#[test]
fn put_item_in_drawer() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::PutItemInDrawer, seed);
        open_drawer(&mut s);
        assert!(!s.success());
        s.pick("item", 0.0, 0.25);
        let drop = s.sim.drop_point("drawer").unwrap();
        s.go([drop[0], drop[1], drop[2] + 0.08]);
        assert!(!s.success());
        s.grip(1.0);
        s.wait(10);
        assert!(s.success(), "seed {seed}: item {:?}", s.pos("item"));
    }
}

#[test]
fn item_dropped_beside_the_drawer_is_no_success() {
    let mut s = Script::new(TaskId::PutItemInDrawer, 1);
    open_drawer(&mut s);
    s.pick("item", 0.0, 0.25);
    s.rel([-0.05, 0.0, -0.2]);
    s.grip(1.0);
    s.wait(5);
    assert!(!s.success());
}

#[test]
fn sponge_in_plate() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::SpongeInPlate, seed);
        assert!(!s.success());
        s.pick("sponge", 0.0, 0.2);
        let p = s.pos("plate");
        s.go([p[0], p[1], 0.2]);
        s.go([p[0], p[1], 0.035]);
        assert!(!s.success());
        s.grip(1.0);
        s.rel([0.0, 0.0, 0.1]);
        s.wait(3);
        assert!(s.success(), "seed {seed}: sponge {:?}", s.pos("sponge"));
    }
}

#[test]
fn sponge_beside_the_plate_is_no_success() {
    let mut s = Script::new(TaskId::SpongeInPlate, 1);
    s.pick("sponge", 0.0, 0.2);
    let p = s.pos("plate");
    s.go([p[0] - 0.15, p[1] - 0.1, 0.035]);
    s.grip(1.0);
    s.rel([0.0, 0.0, 0.1]);
    assert!(!s.success());
}

fn toy_into_box(s: &mut Script) {
    s.pick("toy", 0.0, 0.25);
    let drop = s.sim.drop_point("box").unwrap();
    s.go([drop[0], drop[1], 0.2]);
    s.grip(1.0);
    s.wait(5);
}

fn close_lid(s: &mut Script) {
    let b = s.pos("box");
    let pivot_x = b[0] + 0.08;
    s.go([b[0], b[1], 0.3]);
    s.go([pivot_x + 0.08, b[1], 0.3]);
    s.go([pivot_x + 0.08, b[1], 0.19]);
    s.go([pivot_x - 0.06, b[1], 0.19]);
    s.wait(5);
    s.rel([-0.1, 0.0, 0.1]);
}

#[test]
fn toy_in_box_and_close() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::ToyInBoxClose, seed);
        toy_into_box(&mut s);
        assert!(!s.success(), "lid still open");
        s.grip(0.0);
        close_lid(&mut s);
        assert_eq!(s.sim.lid_opening(), Some(0.0));
        assert!(s.success(), "seed {seed}: toy {:?}", s.pos("toy"));
    }
}

#[test]
fn lid_closed_without_the_toy_is_no_success() {
    let mut s = Script::new(TaskId::ToyInBoxClose, 1);
    s.grip(0.0);
    close_lid(&mut s);
    assert_eq!(s.sim.lid_opening(), Some(0.0));
    assert!(!s.success());
}

#[test]
fn toy_in_drawer_and_close() {
    for seed in SEEDS {
        let mut s = Script::new(TaskId::ToyInDrawerClose, seed);
        s.pick("toy", 0.0, 0.25);
        let drop = s.sim.drop_point("drawer").unwrap();
        s.go([drop[0], drop[1], drop[2] + 0.08]);
        s.grip(1.0);
        s.wait(8);
        s.rel([0.0, 0.0, 0.05]);
        assert!(!s.success(), "drawer still open");
        s.grip(0.0);
        push_drawer_shut(&mut s, 1.0);
        assert!(
            s.success(),
            "seed {seed}: toy {:?} drawer {:?}",
            s.pos("toy"),
            s.sim.drawer_opening()
        );
    }
}

#[test]
fn drawer_closed_with_the_toy_outside_is_no_success() {
    let mut s = Script::new(TaskId::ToyInDrawerClose, 1);
    s.grip(0.0);
    push_drawer_shut(&mut s, 1.0);
    assert!(!s.success());
}
