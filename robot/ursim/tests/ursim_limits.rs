//! Bounded resources in `sadp-ursim`: a flood of connections to one port is served up to
//! `MAX_CONNECTIONS` and the rest closed at once, a command line with no end is cut at
//! `MAX_LINE` bytes, and the emulator keeps serving everyone else throughout.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use sadp_ur5e::DashboardClient;
use sadp_ursim::MAX_CONNECTIONS;
use ur5e_common::sim;

fn status(addr: SocketAddr) -> String {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s.write_all(b"status\n").unwrap();
    let mut line = String::new();
    BufReader::new(s).read_line(&mut line).unwrap();
    line
}

#[test]
fn five_thousand_connections_to_the_dashboard_are_capped_and_the_emulator_keeps_serving() {
    let sim = sim();
    let dash = sim.addr(sim.ports().dashboard);
    let control = sim.addr(sim.ports().control);
    let started = Instant::now();
    let mut open = Vec::new();
    let mut refused = 0;
    for _ in 0..5000 {
        match TcpStream::connect_timeout(&dash, Duration::from_secs(2)) {
            Ok(s) => open.push(s),
            Err(_) => refused += 1,
        }
    }
    // Each connection either got the welcome line (served) or end-of-stream (over the cap).
    let mut served = 0;
    for s in &mut open {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut first = [0u8; 10];
        match s.read(&mut first) {
            Ok(n) if n > 0 => served += 1,
            _ => refused += 1,
        }
    }
    eprintln!(
        "5000 connections: {served} served, {refused} closed or refused, in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(served <= MAX_CONNECTIONS, "{served} served");
    assert!(served > 0);
    // The other ports are not affected.
    assert!(status(control).starts_with("time="), "control port answers");
    // Once the flood is gone, the dashboard serves again.
    drop(open);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut c = loop {
        if let Ok(c) = DashboardClient::connect(dash, Duration::from_secs(2)) {
            break c;
        }
        assert!(Instant::now() < deadline, "dashboard serves again");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(c.robot_mode().unwrap(), "POWER_OFF");
}

#[test]
fn a_command_line_without_an_end_is_cut_and_its_connection_closed() {
    let sim = sim();
    let dash = sim.addr(sim.ports().dashboard);
    let mut s = TcpStream::connect_timeout(&dash, Duration::from_secs(2)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s.set_write_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut reader = BufReader::new(s.try_clone().unwrap());
    let mut welcome = String::new();
    reader.read_line(&mut welcome).unwrap();
    // 16 MiB of one line: the server stops reading after 4 KiB and closes.
    let junk = vec![b'x'; 1 << 20];
    for _ in 0..16 {
        if s.write_all(&junk).is_err() {
            break;
        }
    }
    // The error line, unless the close (with our unread junk) reset the connection first.
    let mut reply = String::new();
    let _ = reader.read_line(&mut reply);
    assert!(
        reply.is_empty() || reply.starts_with("error line longer than 4096 bytes"),
        "{reply:?}"
    );
    let mut rest = String::new();
    let n = reader.read_line(&mut rest).unwrap_or(0);
    assert_eq!(n, 0, "closed after the error: {rest:?}");
    // Everyone else is still served.
    let mut c = DashboardClient::connect(dash, Duration::from_secs(2)).unwrap();
    assert_eq!(c.robot_mode().unwrap(), "POWER_OFF");
}
