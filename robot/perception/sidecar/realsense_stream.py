"""RealSense D435 sidecar for sadp-perception (robot/perception/src/realsense.rs).

Streams depth aligned to colour, the colour intrinsics, timestamps and the camera serial over a
loopback TCP socket. The Rust adapter spawns this script, reads ONE JSON line from stdout:

    {"ready": true, "port": P, "serial": "...", "model": "...", "width": W, "height": H,
     "fx": .., "fy": .., "ppx": .., "ppy": .., "depth_scale": 0.001}
or  {"error": "no RealSense camera attached (pyrealsense2 found 0 devices)"}   (then exit 2)

then connects to 127.0.0.1:P and receives frames, each:
    u32 little-endian header length, header JSON {"seq": n, "t": capture time (s, host clock),
    "sent": send time (s, same clock)}, depth (W*H u16 LE, units of depth_scale), colour
    (W*H*3 bytes, rgb8).

`--synthetic` streams generated frames without a camera (tests of the protocol and of the
adapter's supervision); `--exit-after N` exits after N frames (a simulated crash).
"""

import argparse
import json
import socket
import struct
import sys
import time

NO_CAMERA = "no RealSense camera attached (pyrealsense2 found 0 devices)"


def say(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def fail(message, code):
    say({"error": message})
    sys.exit(code)


class Synthetic:
    """A tilted plane with a box on it, at the requested size."""

    serial = "synthetic"
    model = "synthetic"

    def __init__(self, w, h, fps):
        self.w, self.h, self.period = w, h, 1.0 / fps
        self.fx = self.fy = w / 2 / 0.6873  # tan(34.5°): the D435 colour field of view
        self.ppx, self.ppy = w / 2 - 0.5, h / 2 - 0.5
        self.depth_scale = 0.001
        row = bytearray()
        for u in range(w):
            row += struct.pack("<H", 800 + (u * 200) // max(w, 1))
        box = bytearray(row)
        for u in range(w // 3, w // 2):
            box[2 * u:2 * u + 2] = struct.pack("<H", 700)
        rows = [box if h // 3 <= v < h // 2 else row for v in range(h)]
        self.depth = b"".join(bytes(r) for r in rows)
        self.colour = bytes([120, 110, 100]) * (w * h)

    def next(self):
        time.sleep(self.period)
        return time.time(), self.depth, self.colour


class Device:
    def __init__(self, rs, w, h, fps, serial):
        ctx = rs.context()
        devices = list(ctx.query_devices())
        if not devices:
            fail(NO_CAMERA, 2)
        serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
        if serial and serial not in serials:
            fail(f"RealSense camera {serial} not attached (attached: {', '.join(serials)})", 2)
        self.serial = serial or serials[0]
        dev = devices[serials.index(self.serial)]
        self.model = dev.get_info(rs.camera_info.name)
        self.rs = rs
        cfg = rs.config()
        cfg.enable_device(self.serial)
        cfg.enable_stream(rs.stream.depth, w, h, rs.format.z16, fps)
        cfg.enable_stream(rs.stream.color, w, h, rs.format.rgb8, fps)
        self.pipe = rs.pipeline(ctx)
        try:
            profile = self.pipe.start(cfg)
        except RuntimeError as e:
            fail(f"RealSense {self.serial} ({self.model}) cannot stream {w}x{h} at {fps} Hz: {e}", 3)
        self.depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        self.align = rs.align(rs.stream.color)
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.w, self.h = intr.width, intr.height
        self.fx, self.fy, self.ppx, self.ppy = intr.fx, intr.fy, intr.ppx, intr.ppy

    def next(self):
        try:
            frames = self.pipe.wait_for_frames(2000)
        except RuntimeError as e:
            print(f"RealSense {self.serial}: no frames for 2 s ({e}): unplugged?", file=sys.stderr)
            sys.exit(4)
        frames = self.align.process(frames)
        depth, colour = frames.get_depth_frame(), frames.get_color_frame()
        domain = colour.get_frame_timestamp_domain()
        if domain in (self.rs.timestamp_domain.global_time, self.rs.timestamp_domain.system_time):
            t = colour.get_timestamp() / 1000.0
        else:
            t = time.time()
        return t, bytes(depth.get_data()), bytes(colour.get_data())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--serial", default="")
    ap.add_argument("--synthetic", action="store_true")
    ap.add_argument("--exit-after", type=int, default=0)
    a = ap.parse_args()
    if a.synthetic:
        cam = Synthetic(a.width, a.height, a.fps)
    else:
        try:
            import pyrealsense2 as rs
        except ImportError as e:
            fail(f"no RealSense camera can be opened: pyrealsense2 cannot be imported ({e}); "
                 "pip install pyrealsense2 (and apt-get install libusb-1.0-0)", 3)
        cam = Device(rs, a.width, a.height, a.fps, a.serial)
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    say({"ready": True, "port": srv.getsockname()[1], "serial": cam.serial, "model": cam.model,
         "width": cam.w, "height": cam.h, "fx": cam.fx, "fy": cam.fy, "ppx": cam.ppx,
         "ppy": cam.ppy, "depth_scale": cam.depth_scale})
    srv.settimeout(10.0)
    try:
        conn, _ = srv.accept()
    except socket.timeout:
        print("nobody connected within 10 s", file=sys.stderr)
        sys.exit(5)
    seq = 0
    while True:
        t, depth, colour = cam.next()
        header = json.dumps({"seq": seq, "t": t, "sent": time.time()}).encode()
        try:
            conn.sendall(struct.pack("<I", len(header)) + header + depth + colour)
        except OSError:
            return  # the adapter went away
        seq += 1
        if a.exit_after and seq >= a.exit_after:
            print(f"exiting after {seq} frames (--exit-after)", file=sys.stderr)
            sys.exit(1)


if __name__ == "__main__":
    main()
