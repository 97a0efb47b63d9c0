//! A loopback HTTP server that replays scripted responses, standing in for an OpenAI-compatible
//! endpoint (the real API cannot be reached from the test machine, so the LLM planner is tested
//! against recorded-style responses).

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::mpsc::{Receiver, channel};
use std::thread;
use std::time::Duration;

/// One scripted answer: wait `delay`, then send `status` with `body`.
#[derive(Clone)]
pub(crate) struct Reply {
    pub(crate) delay: Duration,
    pub(crate) status: u16,
    pub(crate) body: String,
}

impl Reply {
    pub(crate) fn ok(body: &str) -> Self {
        Self {
            delay: Duration::ZERO,
            status: 200,
            body: body.to_owned(),
        }
    }
    pub(crate) fn status(status: u16, body: &str) -> Self {
        Self {
            delay: Duration::ZERO,
            status,
            body: body.to_owned(),
        }
    }
    pub(crate) fn slow(delay: Duration, body: &str) -> Self {
        Self {
            delay,
            status: 200,
            body: body.to_owned(),
        }
    }
}

/// A recorded request: its request line, headers (lower-cased names) and body.
pub(crate) struct Request {
    pub(crate) line: String,
    pub(crate) headers: Vec<(String, String)>,
    pub(crate) body: String,
}

/// Starts the server; it answers one connection per reply, in order. Returns the base URL and
/// the channel of the requests it received.
pub(crate) fn serve(replies: Vec<Reply>) -> (String, Receiver<Request>) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind loopback");
    let url = format!("http://{}/v1", listener.local_addr().expect("addr"));
    let (tx, rx) = channel();
    thread::spawn(move || {
        for reply in replies {
            let Ok((stream, _)) = listener.accept() else {
                return;
            };
            let tx = tx.clone();
            // Each connection on its own thread, so a slow reply does not hold up the next one.
            thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().expect("clone"));
                let mut line = String::new();
                reader.read_line(&mut line).ok();
                let mut headers = Vec::new();
                loop {
                    let mut h = String::new();
                    if reader.read_line(&mut h).unwrap_or(0) == 0 || h == "\r\n" {
                        break;
                    }
                    if let Some((k, v)) = h.trim_end().split_once(':') {
                        headers.push((k.trim().to_ascii_lowercase(), v.trim().to_owned()));
                    }
                }
                let len = headers
                    .iter()
                    .find(|(k, _)| k == "content-length")
                    .and_then(|(_, v)| v.parse().ok())
                    .unwrap_or(0usize);
                let mut body = vec![0u8; len];
                reader.read_exact(&mut body).ok();
                tx.send(Request {
                    line: line.trim_end().to_owned(),
                    headers,
                    body: String::from_utf8_lossy(&body).into_owned(),
                })
                .ok();
                thread::sleep(reply.delay);
                let mut stream = stream;
                let response = format!(
                    "HTTP/1.1 {} Replay\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{}",
                    reply.status,
                    reply.body.len(),
                    reply.body
                );
                stream.write_all(response.as_bytes()).ok();
            });
        }
    });
    (url, rx)
}
