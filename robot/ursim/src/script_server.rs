//! The script ports (primary 30001, secondary 30002, real-time 30003): a client writes a URScript
//! program (`def name(): … end`) and the controller starts it. ur_rtde writes its ~42 KB script
//! and never reads; the program is complete at a top-level `end` line or when the client pauses.

use std::io::Read;
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::Shared;

pub(super) fn spawn(l: TcpListener, shared: Arc<Shared>) -> std::thread::JoinHandle<()> {
    super::accept_loop(l, shared, serve)
}

/// Byte length of the first complete top-level program in `buf` (through its `end` line).
fn complete_program(buf: &str) -> Option<usize> {
    let mut offset = 0;
    let mut in_def = false;
    for line in buf.split_inclusive('\n') {
        let end = offset + line.len();
        let bare = line.trim_end();
        if !in_def && (bare.starts_with("def ") || bare.starts_with("sec ")) {
            in_def = true;
        } else if in_def && bare == "end" && line.ends_with('\n') {
            return Some(end);
        }
        offset = end;
    }
    None
}

/// The longest program accepted (ur_rtde's is about 42 KB): a client that sends more without a
/// complete program is disconnected.
pub(crate) const MAX_PROGRAM: usize = 1 << 20;

fn serve(stream: TcpStream, shared: Arc<Shared>) {
    let id = shared.register(&stream);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
    let mut reader = stream;
    let mut buf = String::new();
    let mut raw = Vec::new();
    let mut last_data = Instant::now();
    let mut chunk = [0u8; 16384];
    let flush = |text: &str| {
        if text.contains("def ") {
            let _ = shared.load_program(text);
        }
    };
    while !shared.shutdown.load(std::sync::atomic::Ordering::SeqCst) {
        match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => {
                if raw.len() + n > MAX_PROGRAM {
                    break;
                }
                raw.extend_from_slice(&chunk[..n]);
                buf = String::from_utf8_lossy(&raw).into_owned();
                last_data = Instant::now();
                while let Some(end) = complete_program(&buf) {
                    flush(&buf[..end]);
                    raw.drain(..end.min(raw.len()));
                    buf = String::from_utf8_lossy(&raw).into_owned();
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                // A client that stopped writing mid-program: take what it sent.
                if !buf.trim().is_empty() && last_data.elapsed() > Duration::from_millis(300) {
                    flush(&buf);
                    raw.clear();
                    buf.clear();
                }
            }
            Err(_) => break,
        }
    }
    if !buf.trim().is_empty() && raw.len() <= MAX_PROGRAM {
        flush(&buf);
    }
    shared.unregister(id);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_top_level_end_only() {
        let p = "def f():\n  if x:\n    y()\n  end\nend\nrest";
        assert_eq!(complete_program(p), Some(p.len() - 4));
        assert_eq!(complete_program("def f():\n  if x:\n  end\n"), None);
    }
}
