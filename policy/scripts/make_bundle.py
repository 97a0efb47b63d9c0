"""Build a policy bundle with the trainer's own pipeline (for the Rust parity test and the bench).

A synthetic training set in the DESIGN §4.5 layout (`sadp_train.synthetic`), a few steps of
`sadp-train fit`, and the bundle it exports (format 3: encoder.onnx, film_step.onnx,
denoiser.onnx, policy.json, parity.safetensors, parity.json) moved to OUT. The trainer is this
checkout's (train/ first on the path), not whichever one the venv has installed. No model file is committed: tests and the bench
build what they need.

    .venv/bin/python policy/scripts/make_bundle.py --out DIR [--variant sadp] [--tiny] [--steps 2]
        [--actions relative|absolute]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "train"))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--variant", default="sadp")
    p.add_argument("--tiny", action="store_true", help="the trainer's tiny network (tests)")
    p.add_argument("--steps", type=int, default=2, help="training steps (weights barely matter here)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--actions", choices=("relative", "absolute"), default=None,
                   help="what the network predicts (sadp-train fit --actions; default: the trainer's)")
    p.add_argument("--checkpoint", type=Path, default=None, help="also keep the checkpoint (EMA weights) here")
    args = p.parse_args()

    from sadp_train.cli import main as train_main
    from sadp_train.synthetic import write_synthetic

    with tempfile.TemporaryDirectory(prefix="sadp-bundle-") as tmp:
        data = write_synthetic(Path(tmp) / "set", episodes=3, points=512, seed=args.seed + 2)
        run = Path(tmp) / "run"
        argv = ["fit", str(data), "--variant", args.variant, "--out", str(run), "--max-steps", str(args.steps),
                "--batch-size", "8", "--seed", str(args.seed), "--progress", "none", "--threads", "1", "--device", "cpu", "--no-export"]
        if args.tiny:
            argv.append("--tiny")
        if args.actions is not None:
            argv += ["--actions", args.actions]
        rc = train_main(argv)
        if rc != 0:
            return rc
        rc = train_main(["export", str(run / "checkpoint.pt"), "--out", str(Path(tmp) / "bundle")])
        if rc != 0:
            return rc
        if args.checkpoint is not None:
            args.checkpoint.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(run / "checkpoint.pt", args.checkpoint)
        if args.out.exists():
            shutil.rmtree(args.out)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(Path(tmp) / "bundle"), str(args.out))
    print(f"bundle ({args.variant}{', tiny' if args.tiny else ''}) written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
