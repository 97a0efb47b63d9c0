"""`sadp-lerobot export SET --out DIR` and `sadp-lerobot read DIR --out WORK` (run by
`sadp-tui export --lerobot` and `sadp-tui import lerobot`). Offline: nothing is fetched from the
Hugging Face Hub. A failure is one line on stderr, `sadp-lerobot: <Error>: <message>`, exit 1."""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import sys
import tempfile


def _offline() -> str:
    """No network at run time, and the datasets cache in a scratch folder of this run."""
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["HF_DATASETS_OFFLINE"] = "1"
    cache = tempfile.mkdtemp(prefix="sadp-lerobot-cache-")
    os.environ.setdefault("HF_DATASETS_CACHE", cache)
    return cache


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="sadp-lerobot", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("export", help="a sadp training set as a LeRobot v3.0 dataset")
    e.add_argument("set", help="training-set folder (dataset.safetensors + manifest.json)")
    e.add_argument("--out", required=True, help="dataset folder to create (must not exist)")
    e.add_argument("--repo-id", help="the dataset's repo_id [default: sadp/<out folder name>]")
    e.add_argument("--progress", choices=("jsonl", "none"), default="none")
    r = sub.add_parser("read", help="a LeRobot v3.0 dataset as the intermediate of `sadp-tui import lerobot`")
    r.add_argument("dataset", help="LeRobot dataset folder (meta/info.json, data/, ...)")
    r.add_argument("--out", required=True, help="work folder for episodes.json + episode-*.safetensors")
    args = p.parse_args(argv)
    cache = _offline()
    # LeRobot's notes (no torchcodec here: pyav decodes) and datasets' bars stay off the terminal.
    logging.basicConfig(level=logging.ERROR)
    try:
        import datasets

        datasets.disable_progress_bars()
        if args.command == "export":
            from sadp_lerobot.export import export

            result = export(args.set, args.out, args.repo_id, args.progress)
        else:
            from sadp_lerobot.read import read

            result = read(args.dataset, args.out)
        print(json.dumps({"event": "done", **result}), flush=True)
        return 0
    except Exception as exc:  # one line, whatever failed
        msg = " ".join(str(exc).split())
        print(f"sadp-lerobot: {type(exc).__name__}: {msg}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
