//! [`HttpSegmenter`]: an open-vocabulary segmentation service behind [`TargetSegmenter`]
//! (default off; `SADP_SEGMENTER_URL=http://host:port/path` turns it on). One `POST` per object
//! not yet picked, JSON in and out:
//!
//! request `{"object": "bin", "width": W, "height": H, "image_rgb8_base64": "...",
//! "clusters": [{"index": 0, "pixel_box": [u0, v0, u1, v1], "centroid": [x, y, z], "points": n}]}`;
//! reply `{"index": 1}` (the cluster showing the object) or `{"index": null}`.
//!
//! The timeout is an overall deadline for the call (resolve, connect, send, the last byte of the
//! reply), and the reply is capped at [`MAX_REPLY_BYTES`]: a slow or endless service cannot hold
//! the robot worker.

use std::io::Write;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use super::PerceptionError;
use super::select::{ClusterSummary, TargetSegmenter};
use crate::bounded;
use sadp_robot::camera::CameraFrame;

/// The most bytes of a segmenter reply (headers and body; the answer is one small JSON object).
pub(crate) const MAX_REPLY_BYTES: usize = 1 << 20;

/// A segmentation service at a plain `http://` URL.
#[derive(Debug, Clone)]
pub struct HttpSegmenter {
    host: String,
    port: u16,
    path: String,
    timeout: Duration,
}

fn err(m: impl Into<String>) -> PerceptionError {
    PerceptionError::Selection(m.into())
}

impl HttpSegmenter {
    /// Parses `http://host[:port][/path]`.
    pub fn new(url: &str, timeout: Duration) -> Result<Self, PerceptionError> {
        let rest = url
            .strip_prefix("http://")
            .ok_or_else(|| err(format!("segmenter URL {url:?}: only http:// is supported")))?;
        let (authority, path) = rest
            .split_once('/')
            .map_or((rest, "/".to_string()), |(a, p)| (a, format!("/{p}")));
        let (host, port) = match authority.rsplit_once(':') {
            Some((h, p)) => (
                h,
                p.parse()
                    .map_err(|_| err(format!("segmenter URL {url:?}: bad port")))?,
            ),
            None => (authority, 80),
        };
        if host.is_empty() {
            return Err(err(format!("segmenter URL {url:?}: no host")));
        }
        Ok(Self {
            host: host.into(),
            port,
            path,
            timeout,
        })
    }

    fn post(&self, body: &[u8]) -> Result<String, String> {
        let deadline = Instant::now() + self.timeout;
        let late = |e: String| {
            if e.contains("deadline") {
                format!(
                    "no complete reply within {:.1} s",
                    self.timeout.as_secs_f64()
                )
            } else {
                e
            }
        };
        let addr = (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map_err(|e| e.to_string())?
            .next()
            .ok_or("no address")?;
        let left = || bounded::time_left(deadline).map_err(late);
        let mut s = TcpStream::connect_timeout(&addr, left()?).map_err(|e| e.to_string())?;
        s.set_write_timeout(Some(left()?))
            .map_err(|e| e.to_string())?;
        let head = format!(
            "POST {} HTTP/1.1\r\nHost: {}:{}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
            self.path,
            self.host,
            self.port,
            body.len()
        );
        s.write_all(head.as_bytes())
            .and_then(|()| s.write_all(body))
            .map_err(|e| e.to_string())?;
        let reply = bounded::read_to_end_by(&mut s, MAX_REPLY_BYTES, deadline).map_err(late)?;
        let text = String::from_utf8_lossy(&reply);
        let (head, body) = text
            .split_once("\r\n\r\n")
            .ok_or("no HTTP header in the reply")?;
        let status = head.lines().next().unwrap_or_default();
        if !status
            .split_whitespace()
            .nth(1)
            .is_some_and(|c| c.starts_with('2'))
        {
            return Err(format!("HTTP status {status:?}"));
        }
        if head
            .to_ascii_lowercase()
            .contains("transfer-encoding: chunked")
        {
            return Err("chunked replies are not supported: send Content-Length".into());
        }
        Ok(body.to_string())
    }
}

fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            out.push(if i <= c.len() {
                A[((n >> shift) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    out
}

impl TargetSegmenter for HttpSegmenter {
    fn pick(
        &mut self,
        object: &str,
        frame: &CameraFrame,
        clusters: &[ClusterSummary],
    ) -> Result<Option<usize>, PerceptionError> {
        let list: Vec<serde_json::Value> = clusters
            .iter()
            .map(|c| {
                serde_json::json!({"index": c.index, "pixel_box": c.pixel_box,
                    "centroid": c.centroid, "points": c.points})
            })
            .collect();
        let body = serde_json::json!({
            "object": object,
            "width": frame.rgb.width,
            "height": frame.rgb.height,
            "image_rgb8_base64": base64(&frame.rgb.data),
            "clusters": list,
        });
        let url = format!("http://{}:{}{}", self.host, self.port, self.path);
        let reply = self
            .post(body.to_string().as_bytes())
            .map_err(|e| err(format!("segmenter {url} for {object:?}: {e}")))?;
        let v: serde_json::Value = serde_json::from_str(reply.trim()).map_err(|e| {
            err(format!(
                "segmenter {url}: reply is not JSON ({e}): {reply:.80}"
            ))
        })?;
        match v.get("index") {
            Some(serde_json::Value::Null) => Ok(None),
            Some(i) => match i.as_u64().map(|i| i as usize) {
                Some(i) if i < clusters.len() => Ok(Some(i)),
                _ => Err(err(format!(
                    "segmenter {url}: index {i} is not one of the {} clusters",
                    clusters.len()
                ))),
            },
            None => Err(err(format!(
                "segmenter {url}: reply has no \"index\": {reply:.80}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_examples() {
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(b"fooba"), "Zm9vYmE=");
        assert_eq!(base64(b"foob"), "Zm9vYg==");
        assert_eq!(base64(b""), "");
    }

    #[test]
    fn urls_are_parsed_or_refused_in_one_line() {
        let s =
            HttpSegmenter::new("http://127.0.0.1:8080/segment", Duration::from_secs(1)).unwrap();
        assert_eq!(
            (s.host.as_str(), s.port, s.path.as_str()),
            ("127.0.0.1", 8080, "/segment")
        );
        let s = HttpSegmenter::new("http://seg.local", Duration::from_secs(1)).unwrap();
        assert_eq!((s.port, s.path.as_str()), (80, "/"));
        let e = HttpSegmenter::new("https://x", Duration::from_secs(1))
            .unwrap_err()
            .to_string();
        assert!(e.contains("only http://"), "{e}");
    }

    fn frame() -> CameraFrame {
        use sadp_core::{DepthImage, RgbImage};
        CameraFrame {
            rgb: RgbImage {
                width: 2,
                height: 1,
                data: vec![0; 6],
            },
            depth: DepthImage {
                width: 2,
                height: 1,
                data: vec![1.0; 2],
            },
            object_ids: Vec::new(),
            intrinsics: sadp_robot::camera::Intrinsics {
                width: 2,
                height: 1,
                fx: 1.0,
                fy: 1.0,
                cx: 1.0,
                cy: 0.5,
            },
            extrinsics: sadp_robot::kinematics::Transform::IDENTITY,
            t: 0.0,
        }
    }

    /// A service that reads the request, then sends `reply` in pieces of `piece` bytes every
    /// `pause`, forever when `endless`.
    fn service(reply: &'static [u8], piece: usize, pause: Duration, endless: bool) -> String {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}/segment", listener.local_addr().unwrap());
        std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            let mut buf = [0u8; 4096];
            // The request is small: one read takes its head (the body is not needed).
            let _ = std::io::Read::read(&mut s, &mut buf);
            loop {
                for c in reply.chunks(piece) {
                    std::thread::sleep(pause);
                    if s.write_all(c).is_err() {
                        return;
                    }
                }
                if !endless {
                    // Read what is left of the request before closing: a socket closed with
                    // unread input sends a reset, which can reach the client before the reply
                    // ("connection reset by peer", seen once under load).
                    let _ = s.shutdown(std::net::Shutdown::Write);
                    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
                    while matches!(std::io::Read::read(&mut s, &mut buf), Ok(n) if n > 0) {}
                    return;
                }
            }
        });
        url
    }

    fn pick(url: &str, timeout: Duration) -> (Result<Option<usize>, PerceptionError>, Duration) {
        let mut seg = HttpSegmenter::new(url, timeout).unwrap();
        let clusters = [ClusterSummary {
            index: 0,
            pixel_box: [0, 0, 1, 1],
            centroid: [0.0; 3],
            size: [0.1; 3],
            points: 10,
        }];
        let started = Instant::now();
        (seg.pick("bin", &frame(), &clusters), started.elapsed())
    }

    #[test]
    fn a_slow_drip_segmenter_is_cut_at_the_overall_deadline() {
        // Every byte arrives within any per-read timeout; the whole reply would take 10 s.
        let reply = b"HTTP/1.1 200 OK\r\nContent-Length: 14\r\n\r\n{\"index\": 0}  ";
        let url = service(reply, 1, Duration::from_millis(200), false);
        let (result, took) = pick(&url, Duration::from_millis(600));
        let err = result.unwrap_err().to_string();
        assert!(err.contains("no complete reply within 0.6 s"), "{err}");
        assert!(took < Duration::from_secs(3), "{took:?}");
    }

    #[test]
    fn an_endless_segmenter_reply_is_cut_at_the_cap() {
        let url = service(&[b'x'; 64 * 1024], 64 * 1024, Duration::ZERO, true);
        let (result, _) = pick(&url, Duration::from_secs(30));
        let err = result.unwrap_err().to_string();
        assert!(err.contains("reply longer than 1048576 bytes"), "{err}");
    }

    #[test]
    fn a_prompt_segmenter_reply_is_read() {
        let reply = b"HTTP/1.1 200 OK\r\nContent-Length: 12\r\n\r\n{\"index\": 0}";
        let url = service(reply, 7, Duration::from_millis(1), false);
        let (result, _) = pick(&url, Duration::from_secs(5));
        assert_eq!(result.unwrap(), Some(0));
    }
}
