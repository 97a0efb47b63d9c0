//! The emulator's RTDE server (30004): one thread reads requests and input packages, one streams
//! output packages at each recipe's frequency once the client has sent START.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use sadp_ur5e::fields::{FieldType, input_type, output_type};
use sadp_ur5e::protocol::{
    Direction, MessageLevel, Packet, ProtocolError, TYPE_SETUP_INPUTS, TYPE_SETUP_OUTPUTS, pack,
    unpack,
};

use super::{Malformation, Shared, lock};

#[derive(Debug)]
struct OutRecipe {
    id: u8,
    names: Vec<String>,
    period: f64,
    next_send: f64,
}

#[derive(Debug, Default)]
struct Conn {
    outputs: Vec<OutRecipe>,
    inputs: HashMap<u8, (Vec<String>, Vec<FieldType>)>,
    next_out: u8,
    next_in: u8,
}

pub(super) fn spawn(l: TcpListener, shared: Arc<Shared>) -> std::thread::JoinHandle<()> {
    super::accept_loop(l, shared, serve)
}

fn send(w: &Mutex<TcpStream>, p: &Packet, ty: Option<u8>) -> bool {
    match p.encode_as(ty) {
        Ok(bytes) => lock(w).write_all(&bytes).is_ok(),
        Err(_) => false,
    }
}

fn text(w: &Mutex<TcpStream>, level: MessageLevel, message: String) {
    send(
        w,
        &Packet::TextMessage {
            message,
            source: "sadp-ursim".into(),
            level,
        },
        None,
    );
}

fn serve(stream: TcpStream, shared: Arc<Shared>) {
    let id = shared.register(&stream);
    shared.rtde_clients.fetch_add(1, Ordering::SeqCst);
    let Ok(w) = stream.try_clone() else { return };
    // A client that stops reading is dropped rather than stalling the controller.
    let _ = w.set_write_timeout(Some(Duration::from_secs(1)));
    let writer = Arc::new(Mutex::new(w));
    let conn = Arc::new(Mutex::new(Conn {
        next_out: 1,
        next_in: 1,
        ..Conn::default()
    }));
    let started = Arc::new(AtomicBool::new(false));
    let alive = Arc::new(AtomicBool::new(true));
    let streamer = {
        let (shared, writer, conn, started, alive) = (
            shared.clone(),
            writer.clone(),
            conn.clone(),
            started.clone(),
            alive.clone(),
        );
        std::thread::spawn(move || stream_outputs(id, &shared, &writer, &conn, &started, &alive))
    };
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let mut reader = stream;
    let mut buf: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 4096];
    'outer: while alive.load(Ordering::SeqCst) && !shared.shutdown.load(Ordering::SeqCst) {
        match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(_) => break,
        }
        loop {
            match Packet::parse(Direction::ToController, &buf) {
                Ok(None) => break,
                Ok(Some((p, ty, used))) => {
                    buf.drain(..used);
                    if !handle(id, &shared, &writer, &conn, &started, p, ty) {
                        break 'outer;
                    }
                }
                Err(e) => {
                    refuse(&writer, &e);
                    break 'outer;
                }
            }
        }
    }
    alive.store(false, Ordering::SeqCst);
    let _ = lock(&writer).shutdown(std::net::Shutdown::Both);
    shared.tick.notify_all();
    let _ = streamer.join();
    shared.unregister(id);
    shared.rtde_clients.fetch_sub(1, Ordering::SeqCst);
}

/// A malformed request: say why in a text message, then close the connection.
fn refuse(w: &Mutex<TcpStream>, e: &ProtocolError) {
    text(
        w,
        MessageLevel::Error,
        format!("closing connection: malformed RTDE package: {e}"),
    );
}

fn handle(
    id: u64,
    shared: &Shared,
    w: &Mutex<TcpStream>,
    conn: &Mutex<Conn>,
    started: &AtomicBool,
    p: Packet,
    ty: u8,
) -> bool {
    match p {
        Packet::RequestProtocolVersion(v) => {
            send(w, &Packet::ProtocolVersionAccepted(v == 1 || v == 2), None)
        }
        Packet::GetControllerVersion => {
            let [major, minor, bugfix, build] = shared.version;
            send(
                w,
                &Packet::ControllerVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                },
                None,
            )
        }
        Packet::SetupOutputs { frequency, names } => {
            let types: Vec<String> = names
                .iter()
                .map(|n| output_type(n).map_or("NOT_FOUND", |t| t.name()).to_owned())
                .collect();
            let valid = frequency.is_finite() && frequency > 0.0 && frequency <= 500.0;
            let ok = valid && !names.is_empty() && types.iter().all(|t| t != "NOT_FOUND");
            // Lock order: `shared.ctl` before a connection's `conn`, never both the other way
            // round (the streamer holds ctl while it reads the recipes).
            let now = lock(&shared.ctl).time;
            let mut c = lock(conn);
            let recipe_id = if ok {
                let rid = c.next_out;
                c.next_out = c.next_out.saturating_add(1);
                c.outputs.push(OutRecipe {
                    id: rid,
                    names,
                    period: 1.0 / frequency,
                    next_send: now,
                });
                rid
            } else {
                0
            };
            drop(c);
            send(
                w,
                &Packet::SetupReply { recipe_id, types },
                Some(TYPE_SETUP_OUTPUTS),
            )
        }
        Packet::SetupInputs { names } => {
            let owners = lock(&shared.input_owner).clone();
            let types: Vec<String> = names
                .iter()
                .map(|n| match input_type(n) {
                    None => "NOT_FOUND".to_owned(),
                    Some(_) if owners.get(n).is_some_and(|o| *o != id) => "IN_USE".to_owned(),
                    Some(t) => t.name().to_owned(),
                })
                .collect();
            let parsed: Vec<Option<FieldType>> =
                types.iter().map(|t| FieldType::from_name(t)).collect();
            let ok = !names.is_empty() && parsed.iter().all(Option::is_some);
            let mut c = lock(conn);
            let recipe_id = if ok {
                let rid = c.next_in;
                c.next_in = c.next_in.saturating_add(1);
                let mut own = lock(&shared.input_owner);
                for n in &names {
                    own.insert(n.clone(), id);
                }
                c.inputs
                    .insert(rid, (names, parsed.into_iter().flatten().collect()));
                rid
            } else {
                0
            };
            drop(c);
            send(
                w,
                &Packet::SetupReply { recipe_id, types },
                Some(TYPE_SETUP_INPUTS),
            )
        }
        Packet::Start => {
            let ok = !lock(conn).outputs.is_empty();
            if ok {
                let now = lock(&shared.ctl).time;
                lock(conn)
                    .outputs
                    .iter_mut()
                    .for_each(|r| r.next_send = now);
            }
            // Reply first, then let the streamer go: the reply must precede the first package.
            let sent = send(w, &Packet::Accepted(ok), Some(ty));
            started.store(ok, Ordering::SeqCst);
            sent
        }
        Packet::Pause => {
            started.store(false, Ordering::SeqCst);
            send(w, &Packet::Accepted(true), Some(ty))
        }
        Packet::Data { recipe_id, payload } => {
            // The recipe is copied out so that `conn` is released before `shared.ctl` is taken:
            // the streamer takes them in the other order (ctl, then conn), and holding conn here
            // while waiting for ctl deadlocked every thread of the emulator.
            let recipe = lock(conn).inputs.get(&recipe_id).cloned();
            let Some((names, types)) = recipe else {
                text(
                    w,
                    MessageLevel::Error,
                    format!(
                        "closing connection: data package for unknown input recipe {recipe_id}"
                    ),
                );
                return false;
            };
            match unpack(&types, &payload) {
                Ok(values) => {
                    let mut ctl = lock(&shared.ctl);
                    for (n, v) in names.iter().zip(values) {
                        ctl.set_input(n, v);
                    }
                    ctl.apply_outputs();
                    true
                }
                Err(e) => {
                    refuse(w, &e);
                    false
                }
            }
        }
        // Replies and text messages have no business arriving at the controller: ignore them.
        _ => true,
    }
}

fn malformed_bytes(m: Malformation) -> Vec<u8> {
    match m {
        Malformation::WrongSize => vec![0, 2, b'U'],
        Malformation::UnknownType => vec![0, 4, b'Q', 0],
    }
}

fn stream_outputs(
    id: u64,
    shared: &Shared,
    w: &Mutex<TcpStream>,
    conn: &Mutex<Conn>,
    started: &AtomicBool,
    alive: &AtomicBool,
) {
    let mut seen = *lock(&shared.tick_count);
    while alive.load(Ordering::SeqCst) && !shared.shutdown.load(Ordering::SeqCst) {
        {
            let mut count = lock(&shared.tick_count);
            while *count == seen && alive.load(Ordering::SeqCst) {
                let (c, _) = shared
                    .tick
                    .wait_timeout(count, Duration::from_millis(100))
                    .unwrap_or_else(|e| e.into_inner());
                count = c;
                if shared.shutdown.load(Ordering::SeqCst) {
                    return;
                }
            }
            seen = *count;
        }
        if !started.load(Ordering::SeqCst) {
            continue;
        }
        let now_us = shared.epoch.elapsed().as_micros() as u64;
        if now_us < shared.late_until_us.load(Ordering::SeqCst) {
            continue;
        }
        let bad = {
            let mut m = lock(&shared.malformed);
            let pos = m.iter().position(|(c, _)| *c == id);
            pos.map(|i| m.remove(i).1)
        };
        if let Some(bad) = bad {
            let _ = lock(w).write_all(&malformed_bytes(bad));
            continue;
        }
        let mut out = Vec::new();
        {
            let ctl = lock(&shared.ctl);
            let mut c = lock(conn);
            for r in c.outputs.iter_mut() {
                if ctl.time + 1e-9 < r.next_send {
                    continue;
                }
                r.next_send += r.period;
                if r.next_send < ctl.time {
                    r.next_send = ctl.time + r.period;
                }
                let values: Vec<_> = r
                    .names
                    .iter()
                    .map(|n| {
                        ctl.output(n)
                            .unwrap_or(sadp_ur5e::fields::Value::Double(0.0))
                    })
                    .collect();
                let p = Packet::Data {
                    recipe_id: r.id,
                    payload: pack(&values),
                };
                if let Ok(b) = p.encode() {
                    out.extend_from_slice(&b);
                }
            }
        }
        if !out.is_empty() && lock(w).write_all(&out).is_err() {
            alive.store(false, Ordering::SeqCst);
        }
    }
}
