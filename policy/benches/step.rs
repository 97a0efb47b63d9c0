//! Per-step latency of the Rust policy runtime and its heap behaviour over 10,000 steps.
//!
//! `make bench-policy` (`policy/scripts/bench_policy.py`) runs this next to
//! `policy/scripts/bench_python.py` (PyTorch eager, onnxruntime-Python) on the same weights.
//! A step = FPS of the new observation (the older one is cached) + text lookup (cached) +
//! encoder + 10 DDIM denoiser calls + the subgoal switch test. Besides the readable line it
//! prints `name=value` lines (`rust_…`, times in ms) for the driver.
//!
//!     cargo bench --workspace --bench step -- --bundle DIR [--threads 1,2] [--steps 2000]
#![allow(unsafe_code)] // the counting global allocator below
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use sadp_core::{Observation, Pose, Proprio, TextEncoder, TextEncoderError};
use sadp_policy::{
    LoadOptions, OnnxPolicy, Policy, PolicyOutput, RobotSpec, SessionOptions, SubgoalSwitcher,
    SwitchMode,
};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static LIVE: AtomicI64 = AtomicI64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        LIVE.fetch_add(l.size() as i64, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as i64, Ordering::Relaxed);
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        LIVE.fetch_add(new as i64 - l.size() as i64, Ordering::Relaxed);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Texts are embedded once and cached by the policy, so the encoder behind them does not enter
/// the per-step figure; this stand-in has the id the synthetic bundle was trained with.
struct CachedOnly(String, usize);
impl TextEncoder for CachedOnly {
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

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|v| v.parse::<u64>().ok())
        })
        .map_or(0, |pages| pages * 4)
}

fn observations(count: usize, n: usize) -> Vec<Observation> {
    // A deterministic blob of n points near the workspace centre, jittered per observation.
    let mut s = 12345u64;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f32 / (1u64 << 53) as f32 - 0.5
    };
    let base: Vec<[f32; 3]> = (0..n)
        .map(|_| [0.1 * r(), 0.45 + 0.1 * r(), 0.05 + 0.05 * r()])
        .collect();
    (0..count)
        .map(|i| Observation {
            t: i as f64 * 0.1,
            proprio: Proprio {
                joint_positions: [0.1; 6],
                joint_velocities: [0.0; 6],
                tcp: Pose::IDENTITY,
                gripper: 1.0,
            },
            target_points: base
                .iter()
                .map(|p| [p[0] + 0.002 * r(), p[1] + 0.002 * r(), p[2] + 0.002 * r()])
                .collect(),
            rgb: None,
            depth: None,
        })
        .collect()
}

fn pct(sorted: &[Duration], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i].as_secs_f64() * 1e3
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let Some(bundle) = arg("--bundle").map(PathBuf::from) else {
        eprintln!(
            "usage: cargo bench -p sadp-policy --bench step -- --bundle DIR [--threads 1,2] [--steps N] [--points N] [--alloc-steps N] [--opt 0-3]"
        );
        return;
    };
    let threads: Vec<usize> = arg("--threads")
        .unwrap_or_else(|| "1,2".into())
        .split(',')
        .filter_map(|t| t.parse().ok())
        .collect();
    let steps: usize = arg("--steps").and_then(|s| s.parse().ok()).unwrap_or(2000);
    let points: usize = arg("--points").and_then(|s| s.parse().ok()).unwrap_or(1024);
    let alloc_steps: usize = arg("--alloc-steps")
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let opt: u8 = arg("--opt").and_then(|s| s.parse().ok()).unwrap_or(3);
    let pool = observations(16, points);
    let manifest =
        sadp_policy::Manifest::read(&bundle.join("policy.json")).unwrap_or_else(|e| panic!("{e}"));
    let text: Arc<dyn TextEncoder> = Arc::new(CachedOnly(
        manifest.text_encoder.id.clone(),
        manifest.text_encoder.dim,
    ));

    for &t in &threads {
        let options = LoadOptions::default()
            .with_session(SessionOptions::with_threads(t).with_optimization_level(opt));
        let mut policy = OnnxPolicy::load(
            &bundle,
            &RobotSpec::new("sim"),
            Some(text.clone()),
            &options,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let mode = SwitchMode::for_variant(policy.info().variant, policy.info().tau);
        let mut switcher = SubgoalSwitcher::new(usize::MAX, mode);
        let mut out = PolicyOutput::default();
        // Histories: [previous, new], so the previous cloud is an FPS cache hit, as in a rollout.
        let histories: Vec<[Observation; 2]> = (0..pool.len())
            .map(|i| [pool[i].clone(), pool[(i + 1) % pool.len()].clone()])
            .collect();
        let mut run = |i: usize, out: &mut PolicyOutput| {
            let h = &histories[i % histories.len()];
            policy
                .step_into(h, "put the block on the plate", "grasp the block", 1, out)
                .unwrap_or_else(|e| panic!("{e}"));
            let _ = switcher.update(out.p_t, false);
        };
        for i in 0..50 {
            run(i, &mut out);
        }
        let mut total = Vec::with_capacity(steps);
        let (mut fps, mut enc, mut den) = (
            Vec::with_capacity(steps),
            Vec::with_capacity(steps),
            Vec::with_capacity(steps),
        );
        for i in 0..steps {
            let t0 = Instant::now();
            run(i, &mut out);
            total.push(t0.elapsed());
            fps.push(out.timings.fps);
            enc.push(out.timings.encoder);
            den.push(out.timings.denoise);
        }
        for v in [&mut total, &mut fps, &mut enc, &mut den] {
            v.sort();
        }
        let mut model: Vec<Duration> = enc.iter().zip(&den).map(|(e, d)| *e + *d).collect();
        model.sort();
        println!(
            "rust-ort               threads={t}  median {:.3} ms  p99 {:.3} ms  (n={steps}; median fps {:.3} encoder {:.3} denoise {:.3} ms; opt level {opt}, {points} raw points)",
            pct(&total, 0.5),
            pct(&total, 0.99),
            pct(&fps, 0.5),
            pct(&enc, 0.5),
            pct(&den, 0.5)
        );
        let key = if t == 1 {
            "rust".to_string()
        } else {
            format!("rust_threads{t}")
        };
        for (name, v) in [
            ("median_ms", pct(&total, 0.5)),
            ("p99_ms", pct(&total, 0.99)),
            ("model_median_ms", pct(&model, 0.5)),
            ("model_p99_ms", pct(&model, 0.99)),
            ("fps_median_ms", pct(&fps, 0.5)),
            ("encoder_median_ms", pct(&enc, 0.5)),
            ("denoise_median_ms", pct(&den, 0.5)),
        ] {
            println!("{key}_{name}={v:.4}");
        }
        if t == threads[0] && alloc_steps > 0 {
            let (a0, l0, r0) = (
                ALLOCS.load(Ordering::Relaxed),
                LIVE.load(Ordering::Relaxed),
                rss_kib(),
            );
            for i in 0..alloc_steps {
                run(i, &mut out);
            }
            let (a1, l1, r1) = (
                ALLOCS.load(Ordering::Relaxed),
                LIVE.load(Ordering::Relaxed),
                rss_kib(),
            );
            let per_step = (a1 - a0) as f64 / alloc_steps as f64;
            println!(
                "heap over {alloc_steps} steps: live Rust heap {:+} bytes, {per_step:.1} Rust allocations/step, RSS {:+} KiB",
                l1 - l0,
                r1 as i64 - r0 as i64
            );
            println!("rust_allocs_per_step={per_step}");
            println!("rust_allocs_total={}", a1 - a0);
            println!("rust_alloc_steps={alloc_steps}");
            println!("rust_live_heap_bytes={}", l1 - l0);
            println!("rust_rss_kib={}", r1 as i64 - r0 as i64);
        }
    }
}
