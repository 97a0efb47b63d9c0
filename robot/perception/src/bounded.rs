//! Reads with a cap on length and, for sockets, an overall deadline: what a sidecar or a service
//! sends is never taken on trust (docs/RELIABILITY.md, "Bounded inputs").

use std::io::{BufRead, Read};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// One line of at most `max` bytes (without its newline); a longer line is an error and the
/// rest of it is not read. `Ok(None)` at the end of the stream.
pub(crate) fn read_line(r: &mut impl BufRead, max: usize) -> Result<Option<String>, String> {
    let mut line = Vec::new();
    let n = r
        .take(max as u64 + 1)
        .read_until(b'\n', &mut line)
        .map_err(|e| e.to_string())?;
    if n == 0 {
        return Ok(None);
    }
    if line.last() == Some(&b'\n') {
        line.pop();
    } else if line.len() > max {
        return Err(format!("a line longer than {max} bytes without a newline"));
    }
    Ok(Some(String::from_utf8_lossy(&line).into_owned()))
}

/// Everything until the peer closes, at most `max` bytes, all of it before `deadline`: a peer
/// that sends one byte at a time cannot hold the caller past it.
pub(crate) fn read_to_end_by(
    s: &mut TcpStream,
    max: usize,
    deadline: Instant,
) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let left = time_left(deadline)?;
        s.set_read_timeout(Some(left)).map_err(|e| e.to_string())?;
        match s.read(&mut buf) {
            Ok(0) => return Ok(out),
            Ok(n) if out.len() + n > max => return Err(format!("reply longer than {max} bytes")),
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Err("the deadline passed".into());
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// What is left until `deadline`, or an error once it has passed.
pub(crate) fn time_left(deadline: Instant) -> Result<Duration, String> {
    deadline
        .checked_duration_since(Instant::now())
        .filter(|d| !d.is_zero())
        .ok_or_else(|| "the deadline passed".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_cut_at_the_cap_and_the_rest_is_not_read() {
        let mut r = std::io::Cursor::new(b"ready\nxxxxxxxxxxxxxxxxxxxx\n".to_vec());
        assert_eq!(read_line(&mut r, 8).unwrap().as_deref(), Some("ready"));
        let err = read_line(&mut r, 8).unwrap_err();
        assert!(err.contains("longer than 8 bytes"), "{err}");
        assert_eq!(r.position(), 6 + 9, "only the cap and one byte were read");
        let mut r = std::io::Cursor::new(b"last".to_vec());
        assert_eq!(read_line(&mut r, 8).unwrap().as_deref(), Some("last"));
        assert_eq!(read_line(&mut r, 8).unwrap(), None);
    }
}
