//! The emulator keeps answering while RTDE clients stream inputs as the servo program does and
//! outputs stream back at 500 Hz: a poller reads its state all along, and a stall of a second is
//! a failure. Regression test for a lock-order inversion (a connection's recipe lock, then the
//! controller lock, in the reader thread; the other order in the streamer) that froze every
//! thread of `sadp-ursim` under the TUI.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use sadp_ur5e::RtdeClient;
use sadp_ur5e::fields::Value;
use ur5e_common::sim;

/// How long the clients stream, and the longest the poller may go without an answer.
const RUN: Duration = Duration::from_secs(3);
const STALL: Duration = Duration::from_secs(1);

#[test]
fn streaming_inputs_and_outputs_never_freezes_the_emulator() {
    let sim = Arc::new(sim());
    let addr = sim.addr(sim.ports().rtde);
    let stop = Arc::new(AtomicBool::new(false));
    let answers = Arc::new(AtomicU64::new(0));
    let sent = Arc::new(AtomicU64::new(0));

    let clients: Vec<_> = (0..4)
        .map(|k| {
            let (stop, sent) = (stop.clone(), sent.clone());
            std::thread::spawn(move || {
                let mut c = RtdeClient::connect(addr, Duration::from_secs(2)).unwrap();
                c.set_read_timeout(Duration::from_secs(2)).unwrap();
                c.negotiate_protocol_version().unwrap();
                c.setup_outputs(&["timestamp", "actual_q"], 500.0).unwrap();
                let field = format!("input_double_register_{}", 24 + k);
                let inputs = c.setup_inputs(&[field.as_str()]).unwrap();
                c.start().unwrap();
                let mut x = 0.0;
                while !stop.load(Ordering::SeqCst) {
                    // Several input packages per output package keep the reader thread busy
                    // while the streamer runs.
                    for _ in 0..4 {
                        x += 1.0;
                        if c.send_inputs(&inputs, &[Value::Double(x)]).is_err() {
                            return;
                        }
                        sent.fetch_add(1, Ordering::SeqCst);
                    }
                    if c.receive().is_err() {
                        return;
                    }
                }
            })
        })
        .collect();

    let poller = {
        let (sim, stop, answers) = (sim.clone(), stop.clone(), answers.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::SeqCst) {
                let _ = sim.snapshot();
                answers.fetch_add(1, Ordering::SeqCst);
                std::thread::sleep(Duration::from_millis(5));
            }
        })
    };

    let start = Instant::now();
    let mut last = (0, Instant::now());
    while start.elapsed() < RUN {
        std::thread::sleep(Duration::from_millis(50));
        let n = answers.load(Ordering::SeqCst);
        if n != last.0 {
            last = (n, Instant::now());
        }
        // The process exits with the test's panic, stuck threads and all.
        assert!(
            last.1.elapsed() < STALL,
            "the emulator stopped answering: no snapshot for {:?} after {} answers and {} input \
             packages",
            last.1.elapsed(),
            n,
            sent.load(Ordering::SeqCst)
        );
    }
    stop.store(true, Ordering::SeqCst);
    poller.join().unwrap();
    for c in clients {
        c.join().unwrap();
    }
    assert!(answers.load(Ordering::SeqCst) > 100);
    assert!(
        sent.load(Ordering::SeqCst) > 1_000,
        "{}",
        sent.load(Ordering::SeqCst)
    );
}
