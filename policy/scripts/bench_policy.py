"""One run, one set of weights: the Rust policy step, the onnxruntime-Python step and the
PyTorch eager step (median and p99 each), the bytes/FLOPs floor, and the ratios, as `name=value`
lines (times in ms) a script can read. `make bench-policy` runs it.

    .venv/bin/python policy/scripts/bench_policy.py (--bundle DIR | --source BUNDLE) [--threads 1]
        [--steps 2000] [--py-steps 300] [--cargo-profile bench]

--source takes a format-2 or format-3 bundle (e.g. policies/close_drawer) and re-exports its
graphs from its weights with the current exporter into a temporary folder (`sadp-train
upgrade-bundle`; the source is never written), then benchmarks the copy; --bundle takes a bundle
as it is (any format: e.g. an older export, to compare graphs on the same weights). `uptime` is printed before and after:
on a shared machine compare only figures of the same run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "train"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def uptime() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def rust_bench(bundle: Path, threads: int, steps: int, profile: str) -> dict[str, float]:
    cmd = ["cargo", "bench", "--workspace", "--bench", "step"]
    if profile != "bench":
        cmd += ["--profile", profile]
    cmd += ["--", "--bundle", str(bundle), "--threads", str(threads), "--steps", str(steps)]
    print("# " + " ".join(cmd), flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"bench_policy: the Rust bench failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    out = {}
    for line in proc.stdout.splitlines():
        if "=" in line and " " not in line:
            k, v = line.split("=", 1)
            out[k] = float(v)
        else:
            print("# " + line)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--bundle", type=Path, help="bundle to benchmark as it is")
    g.add_argument("--source", type=Path, help="format-2 or 3 bundle: benchmark its graphs re-exported by the current exporter (a temporary copy)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=2000, help="Rust steps")
    ap.add_argument("--py-steps", type=int, default=300, help="steps of each Python runtime")
    ap.add_argument("--cargo-profile", default="bench", help="cargo profile of the Rust bench (bench = release)")
    args = ap.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")

    from bench_python import bench_python, flatten

    with tempfile.TemporaryDirectory(prefix="sadp-bench-") as tmp:
        # Absolute: cargo runs the Rust bench from the policy crate's folder.
        bundle = args.bundle.resolve() if args.bundle is not None else None
        if args.source is not None:
            from sadp_train.export import upgrade_bundle

            bundle = Path(tmp) / "bundle"
            upgrade_bundle(args.source, bundle)
            print(f"source={args.source}")
        print(f"bundle={bundle}")
        print(f"load_before={uptime()}", flush=True)
        rust = rust_bench(bundle, args.threads, args.steps, args.cargo_profile)
        py = bench_python(bundle, args.threads, args.py_steps)
        print(f"load_after={uptime()}")
    figures = {**rust, **dict(flatten("", py))}
    for k, v in figures.items():
        print(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    r, eager, onnx, floor = figures["rust_median_ms"], figures["pytorch_eager_median_ms"], figures["onnxruntime_python_median_ms"], figures["floor_ms"]
    ratios = {
        "ratio_eager_over_rust": eager / r,
        "ratio_onnxruntime_python_over_rust": onnx / r,
        "ratio_rust_model_over_floor": figures["rust_model_median_ms"] / floor,
        "ratio_rust_step_over_floor": r / floor,
        "ratio_rust_p99_over_median": figures["rust_p99_ms"] / r,
        "ratio_eager_model_over_rust_model": figures["pytorch_eager_model_median_ms"] / figures["rust_model_median_ms"],
    }
    for k, v in ratios.items():
        print(f"{k}={v:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
