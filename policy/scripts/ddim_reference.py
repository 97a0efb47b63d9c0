"""Reference values of diffusers' DDIMScheduler for the Rust sampler test (policy/tests/ddim.rs).

Prints JSON: alphas_cumprod, timesteps, the initial sample, the eps fed at each step and the
sample after each step (epsilon prediction, squaredcos_cap_v2, clip_sample, set_alpha_to_one,
100 train / 10 inference steps, eta 0). The eps values are large enough to exercise clipping.
"""

import json

import numpy as np
import torch
from diffusers import DDIMScheduler

s = DDIMScheduler(num_train_timesteps=100, beta_schedule="squaredcos_cap_v2", clip_sample=True,
                  set_alpha_to_one=True, steps_offset=0, prediction_type="epsilon")
s.set_timesteps(10)
rng = np.random.default_rng(0)
x = torch.from_numpy(rng.standard_normal((4, 8)).astype(np.float32))
out = {"alphas_cumprod": s.alphas_cumprod.tolist(), "timesteps": [int(t) for t in s.timesteps],
       "sample": x.flatten().tolist(), "eps": [], "trajectory": []}
for t in s.timesteps:
    eps = torch.from_numpy((1.5 * rng.standard_normal((4, 8))).astype(np.float32))
    x = s.step(eps, t, x, eta=0.0).prev_sample
    out["eps"].append(eps.flatten().tolist())
    out["trajectory"].append(x.flatten().tolist())
print(json.dumps(out))
