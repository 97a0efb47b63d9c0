"""Progress as JSON lines on stdout (`--progress jsonl`, drawn by sadp-tui as a bar) or nothing."""

from __future__ import annotations

import json


class Progress:
    def __init__(self, mode: str, total: int) -> None:
        self.mode, self.total, self.done = mode, total, 0

    def update(self, n: int, message: str) -> None:
        self.done += n
        if self.mode == "jsonl":
            print(json.dumps({"event": "step", "step": self.done, "total": self.total, "message": message}), flush=True)

    def close(self) -> None:
        pass
