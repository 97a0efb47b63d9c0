//! The emulator keeps answering while RTDE clients flood it with input packages, unsynchronised
//! with the 500 Hz outputs streamed back to them: a poller reads its state all along, and a stall
//! of a second is a failure. Regression test for a lock-order inversion (a connection's recipe lock, then the
//! controller lock, in the reader thread; the other order in the streamer) that froze every
//! thread of `sadp-ursim` under the TUI.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};

use sadp_ur5e::fields::Value;
use sadp_ur5e::protocol::{Direction, Packet, pack};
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
            std::thread::spawn(move || stream_inputs(addr, 24 + k, &stop, &sent))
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

/// One request, one reply (set-up before streaming).
fn request(s: &mut TcpStream, p: &Packet) -> Packet {
    s.write_all(&p.encode().unwrap()).unwrap();
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        if let Some((reply, _, _)) = Packet::parse(Direction::FromController, &buf).unwrap() {
            return reply;
        }
        let n = s.read(&mut chunk).unwrap();
        assert!(n > 0, "the emulator closed the connection during set-up");
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// A client that streams input packages as fast as the socket takes them, unsynchronised with
/// the 500 Hz outputs it receives (drained on a second thread), so that the emulator's reader
/// thread handles inputs while its streamer sends outputs.
fn stream_inputs(addr: SocketAddr, register: u32, stop: &AtomicBool, sent: &AtomicU64) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    request(&mut s, &Packet::RequestProtocolVersion(2));
    let names = vec!["timestamp".to_owned(), "actual_q".to_owned()];
    request(
        &mut s,
        &Packet::SetupOutputs {
            frequency: 500.0,
            names,
        },
    );
    let names = vec![format!("input_double_register_{register}")];
    let Packet::SetupReply { recipe_id, .. } = request(&mut s, &Packet::SetupInputs { names })
    else {
        panic!("no reply to the input set-up");
    };
    assert_eq!(request(&mut s, &Packet::Start), Packet::Accepted(true));
    let mut drain = s.try_clone().unwrap();
    let drainer = std::thread::spawn(move || {
        let mut chunk = [0u8; 65536];
        while matches!(drain.read(&mut chunk), Ok(n) if n > 0) {}
    });
    let mut x = 0.0;
    while !stop.load(Ordering::SeqCst) {
        x += 1.0;
        let p = Packet::Data {
            recipe_id,
            payload: pack(&[Value::Double(x)]),
        };
        if s.write_all(&p.encode().unwrap()).is_err() {
            break;
        }
        sent.fetch_add(1, Ordering::SeqCst);
    }
    let _ = s.shutdown(std::net::Shutdown::Both);
    let _ = drainer.join();
}
