//! The LLM client's bounds against hostile local servers: a body that announces (and streams)
//! 4 GiB, a body that never ends without announcing its length, and a body that drips one byte
//! at a time past the deadline. Each is one error, fast, with the memory held capped.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use sadp_planner::{LlmConfig, LlmPlanner, MAX_RESPONSE_BYTES, PlanError, Planner};

/// How the server sends its body after the status line.
#[derive(Clone, Copy)]
enum Body {
    /// `content-length: 4 GiB`, then zeros as fast as the client takes them.
    Announced4Gib,
    /// `transfer-encoding: chunked`, chunks of zeros, never a last chunk.
    EndlessChunks,
    /// `content-length: 1000`, then one byte every 50 ms.
    Drip,
}

/// Serves one connection; returns the URL and the count of body bytes it managed to send.
fn serve(body: Body) -> (String, Arc<AtomicU64>) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind loopback");
    let url = format!("http://{}/v1", listener.local_addr().expect("addr"));
    let sent = Arc::new(AtomicU64::new(0));
    let counter = sent.clone();
    thread::spawn(move || {
        let Ok((stream, _)) = listener.accept() else {
            return;
        };
        let mut reader = BufReader::new(stream.try_clone().expect("clone"));
        let mut len = 0usize;
        loop {
            let mut h = String::new();
            if reader.read_line(&mut h).unwrap_or(0) == 0 || h == "\r\n" {
                break;
            }
            if let Some(v) = h.to_ascii_lowercase().strip_prefix("content-length:") {
                len = v.trim().parse().unwrap_or(0);
            }
        }
        let mut request = vec![0u8; len];
        std::io::Read::read_exact(&mut reader, &mut request).ok();
        let mut stream = stream;
        let head = match body {
            Body::Announced4Gib => "content-length: 4294967296\r\n",
            Body::EndlessChunks => "transfer-encoding: chunked\r\n",
            Body::Drip => "content-length: 1000\r\n",
        };
        if stream
            .write_all(
                format!("HTTP/1.1 200 OK\r\ncontent-type: application/json\r\n{head}\r\n")
                    .as_bytes(),
            )
            .is_err()
        {
            return;
        }
        let zeros = vec![b'0'; 64 * 1024];
        loop {
            let result = match body {
                Body::Announced4Gib => stream.write_all(&zeros).map(|()| zeros.len()),
                Body::EndlessChunks => stream
                    .write_all(format!("{:x}\r\n", zeros.len()).as_bytes())
                    .and_then(|()| stream.write_all(&zeros))
                    .and_then(|()| stream.write_all(b"\r\n"))
                    .map(|()| zeros.len()),
                Body::Drip => {
                    thread::sleep(Duration::from_millis(50));
                    stream.write_all(b" ").map(|()| 1)
                }
            };
            match result {
                Ok(n) => counter.fetch_add(n as u64, Ordering::Relaxed),
                Err(_) => return, // the client hung up
            };
        }
    });
    (url, sent)
}

fn planner(url: &str, timeout: Duration) -> LlmPlanner {
    LlmPlanner::new(LlmConfig {
        url: url.to_owned(),
        model: "gpt-4o".into(),
        api_key: Some("sk-test-not-a-real-key".into()),
        timeout,
        retries: 0,
        backoff: Duration::ZERO,
    })
    .expect("the HTTP client builds")
}

fn plan_error(url: &str, timeout: Duration) -> (PlanError, Duration) {
    let started = Instant::now();
    let err = planner(url, timeout)
        .plan("open the drawer", &["drawer".into()])
        .unwrap_err();
    (err, started.elapsed())
}

#[test]
fn a_4_gib_body_is_refused_from_its_length_without_reading_it() {
    let (url, sent) = serve(Body::Announced4Gib);
    let (err, took) = plan_error(&url, Duration::from_secs(30));
    let msg = err.to_string();
    assert!(
        matches!(err, PlanError::BadResponse { .. }) && msg.contains("4294967296"),
        "{msg}"
    );
    assert_eq!(msg.lines().count(), 1, "{msg}");
    assert!(took < Duration::from_secs(10), "{took:?}");
    // The client stopped taking bytes: at most what the socket buffers hold went out.
    assert!(sent.load(Ordering::Relaxed) < 64 << 20, "{sent:?}");
}

#[test]
fn an_endless_body_is_cut_at_the_cap_and_never_held_whole() {
    let (url, sent) = serve(Body::EndlessChunks);
    let (err, took) = plan_error(&url, Duration::from_secs(60));
    let msg = err.to_string();
    assert!(
        matches!(err, PlanError::BadResponse { .. }) && msg.contains("exceeds"),
        "{msg}"
    );
    assert!(took < Duration::from_secs(30), "{took:?}");
    let sent = sent.load(Ordering::Relaxed);
    assert!(
        sent >= MAX_RESPONSE_BYTES as u64 && sent < (MAX_RESPONSE_BYTES as u64) + (64 << 20),
        "{sent} bytes sent"
    );
}

#[test]
fn a_slow_drip_body_ends_at_the_overall_deadline() {
    let (url, sent) = serve(Body::Drip);
    let (err, took) = plan_error(&url, Duration::from_millis(800));
    assert!(matches!(err, PlanError::Timeout { .. }), "{err}");
    // Each byte came well within any per-read timeout; only the overall deadline ends it.
    assert!(took < Duration::from_secs(5), "{took:?}");
    assert!(sent.load(Ordering::Relaxed) >= 3, "{sent:?}");
}
