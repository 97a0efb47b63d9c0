//! After warm-up a policy step allocates nothing on the Rust heap: the graphs' tensors are
//! bound once at load (IoBinding), the FiLM table of format 3 is built at load, the texts are
//! cached, and the output's buffers are reused. Counted by a global allocator on this thread
//! only, for a format-3 bundle (the trainer's) and, where the checkout ships one, a format-2
//! bundle (`policies/close_drawer`).
#![allow(unsafe_code)] // the counting global allocator below
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::Arc;

use sadp_core::{Observation, Pose, Proprio, TextEncoder, TextEncoderError};
use sadp_policy::{LoadOptions, OnnxPolicy, Policy, PolicyOutput, RobotSpec};

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

struct Counting;

fn count() {
    // `try_with`: the thread-locals may be gone while a thread exits.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Rust heap allocations `f` makes on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    ALLOCS.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.with(Cell::get)
}

/// The bundle's text encoder id, with fixed embeddings (texts are cached after the first step).
struct Fixed(String, usize);
impl TextEncoder for Fixed {
    fn id(&self) -> &str {
        &self.0
    }
    fn dim(&self) -> usize {
        self.1
    }
    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextEncoderError> {
        Ok(texts.iter().map(|_| vec![0.01; self.1]).collect())
    }
}

fn observation(i: usize) -> Observation {
    let j = i as f32 * 0.001;
    Observation {
        t: i as f64 * 0.1,
        proprio: Proprio {
            joint_positions: [0.1; 6],
            joint_velocities: [0.0; 6],
            tcp: Pose::IDENTITY,
            gripper: 1.0,
        },
        target_points: (0..300)
            .map(|k| {
                let a = k as f32 * 0.07;
                [
                    0.4 + 0.05 * a.cos() + j,
                    0.05 * a.sin(),
                    0.02 + 0.0001 * k as f32,
                ]
            })
            .collect(),
        rgb: None,
        depth: None,
    }
}

fn steady_state_allocations(dir: &Path) -> (u64, u64) {
    let m = sadp_policy::Manifest::read(&dir.join("policy.json")).unwrap();
    let text: Arc<dyn TextEncoder> = Arc::new(Fixed(m.text_encoder.id.clone(), m.text_encoder.dim));
    let options = LoadOptions::default().with_ort_dylib(common::ort_dylib());
    let mut policy = OnnxPolicy::load(dir, &RobotSpec::new("sim"), Some(text), &options).unwrap();
    let pool: Vec<Observation> = (0..8).map(observation).collect();
    let histories: Vec<[Observation; 2]> = (0..pool.len())
        .map(|i| [pool[i].clone(), pool[(i + 1) % pool.len()].clone()])
        .collect();
    let mut out = PolicyOutput::default();
    let mut step = |i: usize, out: &mut PolicyOutput| {
        policy
            .step_into(
                &histories[i % histories.len()],
                "open the drawer",
                "grasp the handle",
                0,
                out,
            )
            .unwrap();
    };
    let warm = allocations(|| (0..20).for_each(|i| step(i, &mut out)));
    let steady = allocations(|| (20..70).for_each(|i| step(i, &mut out)));
    assert!(out.actions.len() == m.horizon && out.chunk.iter().all(|v| v.is_finite()));
    (warm, steady)
}

#[test]
fn a_step_after_warm_up_allocates_nothing() {
    let (warm, steady) = steady_state_allocations(common::tiny_bundle());
    // The warm-up does allocate (first texts, FPS caches): the counter sees the policy's heap.
    assert!(warm > 0, "the counter counts");
    assert_eq!(
        steady, 0,
        "format 3: Rust allocations in 50 steps after warm-up"
    );
    let shipped = common::workspace().join("policies/close_drawer");
    if shipped.join("policy.json").is_file() {
        let (_, steady) = steady_state_allocations(&shipped);
        assert_eq!(
            steady, 0,
            "format 2: Rust allocations in 50 steps after warm-up"
        );
    }
}
