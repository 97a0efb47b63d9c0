//! [`HttpSegmenter`]: an open-vocabulary segmentation service behind [`TargetSegmenter`]
//! (default off; `SADP_SEGMENTER_URL=http[s]://host:port/path` turns it on). One `POST` per object
//! not yet picked, JSON in and out:
//!
//! request `{"object": "bin", "width": W, "height": H, "image_rgb8_base64": "...",
//! "clusters": [{"index": 0, "pixel_box": [u0, v0, u1, v1], "centroid": [x, y, z], "points": n}]}`;
//! reply `{"index": 1}` (the cluster showing the object) or `{"index": null}`.
//!
//! The timeout is an overall deadline for the call (resolve, connect, send, the last byte of the
//! reply), and the reply's body is capped at [`MAX_REPLY_BYTES`]: a slow or endless service
//! cannot hold the robot worker. Sized and chunked replies, over http or https (reqwest).

use std::time::Duration;

use super::PerceptionError;
use super::select::{ClusterSummary, TargetSegmenter};
use crate::bounded;
use sadp_robot::camera::CameraFrame;

/// The most bytes of a segmenter reply's body (the answer is one small JSON object).
pub(crate) const MAX_REPLY_BYTES: usize = 1 << 20;

/// A segmentation service at an `http://` or `https://` URL (reqwest: TLS with the bundled
/// roots, chunked or sized replies, one overall deadline per call).
#[derive(Debug, Clone)]
pub struct HttpSegmenter {
    url: reqwest::Url,
    client: reqwest::blocking::Client,
    timeout: Duration,
}

fn err(m: impl Into<String>) -> PerceptionError {
    PerceptionError::Selection(m.into())
}

impl HttpSegmenter {
    /// Parses `http[s]://host[:port][/path]`; anything else is refused in one line.
    pub fn new(url: &str, timeout: Duration) -> Result<Self, PerceptionError> {
        let parsed =
            reqwest::Url::parse(url).map_err(|e| err(format!("segmenter URL {url:?}: {e}")))?;
        if !matches!(parsed.scheme(), "http" | "https") {
            return Err(err(format!(
                "segmenter URL {url:?}: expected http:// or https://"
            )));
        }
        if parsed.host_str().is_none_or(str::is_empty) {
            return Err(err(format!("segmenter URL {url:?}: no host")));
        }
        let client = reqwest::blocking::Client::builder()
            // From the start of the connection to the last byte of the reply.
            .timeout(timeout)
            .connect_timeout(timeout)
            .build()
            .map_err(|e| err(format!("segmenter URL {url:?}: HTTP client: {e}")))?;
        Ok(Self {
            url: parsed,
            client,
            timeout,
        })
    }

    fn post(&self, body: Vec<u8>) -> Result<String, String> {
        let no_reply = || {
            format!(
                "no complete reply within {:.1} s",
                self.timeout.as_secs_f64()
            )
        };
        let late = |e: reqwest::Error| {
            if e.is_timeout() {
                no_reply()
            } else {
                let mut text = e.to_string();
                let mut cause = std::error::Error::source(&e);
                while let Some(c) = cause {
                    text = format!("{text}: {c}");
                    cause = c.source();
                }
                text
            }
        };
        let mut reply = self
            .client
            .post(self.url.clone())
            .header(reqwest::header::CONTENT_TYPE, "application/json")
            .body(body)
            .send()
            .map_err(late)?;
        let status = reply.status();
        if !status.is_success() {
            return Err(format!("HTTP status {status}"));
        }
        let bytes = bounded::read_all(&mut reply, MAX_REPLY_BYTES).map_err(|e| {
            if e.contains("timed out") || e.contains("deadline") {
                no_reply()
            } else {
                e
            }
        })?;
        Ok(String::from_utf8_lossy(&bytes).into_owned())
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
        let url = self.url.as_str();
        let reply = self
            .post(body.to_string().into_bytes())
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
        assert_eq!(s.url.as_str(), "http://127.0.0.1:8080/segment");
        let s = HttpSegmenter::new("https://seg.example/v1/pick", Duration::from_secs(1)).unwrap();
        assert_eq!(
            (s.url.port_or_known_default(), s.url.path()),
            (Some(443), "/v1/pick")
        );
        for (bad, why) in [
            ("ftp://x/y", "expected http:// or https://"),
            ("seg.local:8080", "segmenter URL"),
            ("http://", "segmenter URL"),
        ] {
            let e = HttpSegmenter::new(bad, Duration::from_secs(1))
                .unwrap_err()
                .to_string();
            assert!(e.contains(why) && !e.contains('\n'), "{bad}: {e}");
        }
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

    /// A service that reads the request, then sends `head` and `reply` in pieces of `piece`
    /// bytes every `pause`; when `endless`, `reply` again and again after one `head`.
    fn service(
        head: &'static [u8],
        reply: &'static [u8],
        piece: usize,
        pause: Duration,
        endless: bool,
    ) -> String {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}/segment", listener.local_addr().unwrap());
        std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            let mut buf = [0u8; 4096];
            // The request is small: one read takes its head (the body is not needed).
            let _ = std::io::Read::read(&mut s, &mut buf);
            use std::io::Write;
            let mut first = head;
            loop {
                for c in first.chunks(piece).chain(reply.chunks(piece)) {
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
                first = b"";
            }
        });
        url
    }

    fn pick(
        url: &str,
        timeout: Duration,
    ) -> (Result<Option<usize>, PerceptionError>, std::time::Duration) {
        let mut seg = HttpSegmenter::new(url, timeout).unwrap();
        let clusters = [ClusterSummary {
            index: 0,
            pixel_box: [0, 0, 1, 1],
            centroid: [0.0; 3],
            size: [0.1; 3],
            points: 10,
        }];
        let started = std::time::Instant::now();
        (seg.pick("bin", &frame(), &clusters), started.elapsed())
    }

    #[test]
    fn a_slow_drip_segmenter_is_cut_at_the_overall_deadline() {
        // Every byte arrives within any per-read timeout; the whole reply would take 10 s.
        let reply = b"HTTP/1.1 200 OK\r\nContent-Length: 14\r\n\r\n{\"index\": 0}  ";
        let url = service(b"", reply, 1, Duration::from_millis(200), false);
        let (result, took) = pick(&url, Duration::from_millis(600));
        let err = result.unwrap_err().to_string();
        assert!(err.contains("no complete reply within 0.6 s"), "{err}");
        assert!(took < Duration::from_secs(3), "{took:?}");
    }

    #[test]
    fn an_endless_segmenter_reply_is_cut_at_the_cap() {
        // A header that promises 100 MB, then a body that never ends.
        let head = b"HTTP/1.1 200 OK\r\nContent-Length: 100000000\r\n\r\n";
        let url = service(head, &[b'x'; 64 * 1024], 64 * 1024, Duration::ZERO, true);
        let (result, _) = pick(&url, Duration::from_secs(30));
        let err = result.unwrap_err().to_string();
        assert!(err.contains("reply longer than 1048576 bytes"), "{err}");
    }

    #[test]
    fn a_chunked_segmenter_reply_is_read() {
        let reply = b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n5\r\n{\"ind\r\n7\r\nex\": 0}\r\n0\r\n\r\n";
        let url = service(b"", reply, 9, Duration::from_millis(1), false);
        let (result, _) = pick(&url, Duration::from_secs(5));
        assert_eq!(result.unwrap(), Some(0));
    }

    #[test]
    fn a_segmenter_error_status_is_one_line() {
        let reply = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 4\r\n\r\nbusy";
        let url = service(b"", reply, 64, Duration::ZERO, false);
        let (result, _) = pick(&url, Duration::from_secs(5));
        let err = result.unwrap_err().to_string();
        assert!(
            err.contains("HTTP status 503") && !err.contains('\n'),
            "{err}"
        );
    }

    #[test]
    fn a_prompt_segmenter_reply_is_read() {
        let reply = b"HTTP/1.1 200 OK\r\nContent-Length: 12\r\n\r\n{\"index\": 0}";
        let url = service(b"", reply, 7, Duration::from_millis(1), false);
        let (result, _) = pick(&url, Duration::from_secs(5));
        assert_eq!(result.unwrap(), Some(0));
    }
}
