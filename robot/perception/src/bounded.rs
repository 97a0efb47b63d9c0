//! Reads with a cap on length: what a sidecar or a service sends is never taken on trust
//! (docs/RELIABILITY.md, "Bounded inputs"); a service's overall deadline is its HTTP client's.

use std::io::{BufRead, Read};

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

/// Everything `r` gives until its end, at most `max` bytes: more is an error, and no more than
/// one byte past the cap is read.
pub(crate) fn read_all(r: &mut impl Read, max: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    r.take(max as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| e.to_string())?;
    if out.len() > max {
        return Err(format!("reply longer than {max} bytes"));
    }
    Ok(out)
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

    #[test]
    fn a_reply_is_read_whole_or_refused_past_the_cap() {
        assert_eq!(read_all(&mut &b"12345678"[..], 8).unwrap(), b"12345678");
        let err = read_all(&mut &b"123456789"[..], 8).unwrap_err();
        assert!(err.contains("longer than 8 bytes"), "{err}");
    }
}
