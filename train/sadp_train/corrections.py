"""Training on operator corrections (HG-DAgger-style, with Sirius's intervention weighting).

A corrected episode is a policy rollout the operator took over (`sadp-tui`, `o` on the Rollout
screen): its frames carry their source in the training set's `source` tensor (0 policy, 1 teleop,
2 script; docs/FORMATS.md). The denoiser loss of every training frame is weighted:

- operator frames of a corrected episode (what should have happened): `correction_weight`
  (default 2, as Sirius up-weights interventions);
- the `pre_intervention` policy frames right before each takeover (default 8, the steps that made
  the operator intervene): 0 — they are not imitated;
- every other frame (scripted and teleop demonstrations, the policy frames the operator let run,
  which they accepted by not intervening): 1.

The continuation loss is not weighted: boundary labels come from the label revision, whoever
drove the frame. A training set without a `source` tensor (exported before 2026-12-22) weights
every frame 1.
"""

from __future__ import annotations

import numpy as np

POLICY, TELEOP, SCRIPT = 0, 1, 2
DEFAULT_CORRECTION_WEIGHT = 2.0
DEFAULT_PRE_INTERVENTION = 8


def correction_weights(t: dict, correction_weight: float = DEFAULT_CORRECTION_WEIGHT,
                       pre_intervention: int = DEFAULT_PRE_INTERVENTION) -> tuple[np.ndarray, dict]:
    """Per-row loss weights of migrated tensors `t` (rows episode by episode in frame order) and
    a report: corrected episodes, takeovers, operator frames, frames weighted 0."""
    if correction_weight < 0 or not np.isfinite(correction_weight):
        raise ValueError(f"--correction-weight {correction_weight}: must be a finite number >= 0")
    if pre_intervention < 0:
        raise ValueError(f"--pre-intervention {pre_intervention}: must be >= 0 frames")
    n = len(t["episode"])
    weight = np.ones(n, dtype=np.float32)
    report = {"corrected_episodes": 0, "takeovers": 0, "operator_frames": 0, "frames_weighted_zero": 0,
              "correction_weight": float(correction_weight), "pre_intervention": int(pre_intervention),
              "rule": "operator frames of a corrected episode x correction_weight; the pre_intervention policy frames "
                      "before each takeover x 0; every other frame x 1 (sadp_train/corrections.py)"}
    source = t.get("source")
    if source is None:
        report["rule"] = "no source tensor (a training set exported before 2026-12-22): every frame x 1"
        return weight, report
    episode = t["episode"]
    bounds = np.nonzero(np.diff(episode))[0] + 1
    for rows in np.split(np.arange(n), bounds):
        s = source[rows]
        if not ((s == POLICY).any() and (s == TELEOP).any()):
            continue
        report["corrected_episodes"] += 1
        operator = s == TELEOP
        weight[rows[operator]] = correction_weight
        report["operator_frames"] += int(operator.sum())
        # A takeover: a policy frame followed by an operator frame.
        starts = np.nonzero((s[:-1] == POLICY) & (s[1:] == TELEOP))[0] + 1
        report["takeovers"] += int(len(starts))
        for k in starts:
            before = np.arange(max(0, k - pre_intervention), k)
            before = before[s[before] == POLICY]
            weight[rows[before]] = 0.0
    report["frames_weighted_zero"] = int((weight == 0).sum())
    return weight, report
