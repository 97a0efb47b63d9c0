#!/usr/bin/env python3
"""Eye-to-hand calibration sidecar for sadp-perception (robot/perception/src/calibration/sidecar.rs runs it).

OpenCV does the work: chessboard detection (findChessboardCorners + cornerSubPix, else
findChessboardCornersSB), the board pose
in the camera frame (solvePnP, IPPE + Levenberg-Marquardt refinement) and the hand-eye solve
(calibrateHandEye, Tsai-Lenz). The Rust side owns the board geometry and checks the result
itself (AX = XB consistency), so this script only measures and solves.

Protocol: one JSON header line on stdin, then (op "detect") the greyscale images, row-major u8,
concatenated in the header's order. One JSON line on stdout: the answer, or {"error": "..."}
with a non-zero exit status. Transforms are {"rotation": [[3]x3], "translation": [3]}.

  detect: {"op": "detect", "pattern": [cols, rows], "object_points": [[x, y, z], ...] (row-major,
           cols per row, board frame, metres), "dark_probe": [x, y, z], "light_probe": [x, y, z],
           "intrinsics": {"fx", "fy", "cx", "cy"}, "max_reprojection_px": float,
           "images": [{"width", "height"}, ...]}
       -> {"detections": [{"found": true, "camera_T_board": T, "reprojection_px": float}
                          | {"found": false, "reason": str}, ...]}
  solve:  {"op": "solve", "base_T_gripper": [T, ...], "camera_T_board": [T, ...]}
       -> {"base_T_camera": T}
"""

import json
import sys


def fail(message, code=2):
    sys.stdout.write(json.dumps({"error": message}) + "\n")
    sys.stdout.flush()
    sys.exit(code)


try:
    import numpy as np
except ImportError as e:  # pragma: no cover - exercised by the Rust sidecar test
    fail(f"python module numpy missing ({e}); install it: pip install numpy", 3)
try:
    import cv2
except ImportError as e:  # pragma: no cover - exercised by the Rust sidecar test
    fail(f"python module cv2 missing ({e}); install it: pip install opencv-python-headless", 3)


def to_transform(r, t):
    return {"rotation": np.asarray(r, float).tolist(), "translation": np.asarray(t, float).ravel().tolist()}


def from_transform(d):
    return np.asarray(d["rotation"], float), np.asarray(d["translation"], float).reshape(3)


def sample(gray, uv):
    h, w = gray.shape
    u, v = int(round(uv[0])), int(round(uv[1]))
    if not (0 <= u < w and 0 <= v < h):
        return None
    return float(gray[v, u])


def detect_one(gray, req, k):
    cols, rows = req["pattern"]
    obj = np.asarray(req["object_points"], np.float64).reshape(-1, 3)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=flags)
    if found:
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
    else:
        # The sector-based detector copes with steeper views and low contrast; its corners come
        # refined already.
        found, corners = cv2.findChessboardCornersSB(gray, (cols, rows))
    if not found:
        return {"found": False, "reason": "no chessboard found"}
    grid = corners.reshape(rows, cols, 2)
    dist = np.zeros(5)
    dark = np.asarray(req["dark_probe"], float).reshape(1, 3)
    light = np.asarray(req["light_probe"], float).reshape(1, 3)
    best = None
    # The detector's corner order is ambiguous up to a flip of either grid axis; keep the order
    # whose pose shows the board's front face (z towards the camera) with the dark corner square
    # where the board has it.
    for flip_r in (False, True):
        for flip_c in (False, True):
            g = grid[::-1] if flip_r else grid
            g = g[:, ::-1] if flip_c else g
            img = np.ascontiguousarray(g.reshape(-1, 1, 2), np.float64)
            ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
            if not ok:
                continue
            rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
            r, _ = cv2.Rodrigues(rvec)
            if float(r[:, 2] @ tvec.ravel()) >= 0.0:
                continue  # seen from behind: a mirrored order
            proj, _ = cv2.projectPoints(np.vstack([dark, light]), rvec, tvec, k, dist)
            d, l = sample(gray, proj[0, 0]), sample(gray, proj[1, 0])
            if d is None or l is None or d >= l:
                continue  # rotated by 180 degrees
            rep, _ = cv2.projectPoints(obj, rvec, tvec, k, dist)
            err = float(np.sqrt(np.mean(np.sum((rep.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, axis=1))))
            if best is None or err < best[0]:
                best = (err, r, tvec)
    if best is None:
        return {"found": False, "reason": "chessboard found but its orientation is ambiguous"}
    err, r, t = best
    if err > req["max_reprojection_px"]:
        return {"found": False, "reason": f"reprojection error {err:.2f} px above {req['max_reprojection_px']} px"}
    return {"found": True, "camera_T_board": to_transform(r, t), "reprojection_px": err}


def detect(req, stream):
    k_in = req["intrinsics"]
    k = np.array([[k_in["fx"], 0.0, k_in["cx"]], [0.0, k_in["fy"], k_in["cy"]], [0.0, 0.0, 1.0]])
    out = []
    for i, im in enumerate(req["images"]):
        w, h = int(im["width"]), int(im["height"])
        buf = stream.read(w * h)
        if len(buf) != w * h:
            fail(f"image {i}: expected {w * h} bytes of {w}x{h} greyscale, got {len(buf)}")
        gray = np.frombuffer(buf, np.uint8).reshape(h, w)
        out.append(detect_one(gray, req, k))
    return {"detections": out}


def solve(req):
    gripper = [from_transform(t) for t in req["base_T_gripper"]]
    boards = [from_transform(t) for t in req["camera_T_board"]]
    if len(gripper) != len(boards) or len(gripper) < 3:
        fail(f"solve needs at least 3 matching pose pairs, got {len(gripper)} and {len(boards)}")
    # Eye-to-hand: feed base->gripper (the inverse of the robot's pose) where OpenCV takes
    # gripper->base; the result is then camera->base, i.e. base_T_camera.
    r_bg = [r.T for r, _ in gripper]
    t_bg = [-r.T @ t for r, t in gripper]
    r_cb = [r for r, _ in boards]
    t_cb = [t for _, t in boards]
    r, t = cv2.calibrateHandEye(r_bg, t_bg, r_cb, t_cb, method=cv2.CALIB_HAND_EYE_TSAI)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
        fail("Tsai-Lenz returned a non-finite transform (degenerate poses: vary the rotations)")
    return {"base_T_camera": to_transform(r, t)}


def main():
    stream = sys.stdin.buffer
    header = stream.readline()
    try:
        req = json.loads(header)
    except ValueError as e:
        fail(f"bad request header: {e}")
    op = req.get("op")
    if op == "detect":
        ans = detect(req, stream)
    elif op == "solve":
        ans = solve(req)
    else:
        fail(f"unknown op {op!r} (expected detect or solve)")
    sys.stdout.write(json.dumps(ans) + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    try:
        main()
    except cv2.error as e:
        fail("opencv: " + " ".join(str(e).split()))
