"""Shared fixtures: small synthetic training sets in the DESIGN §4.5 layout."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

import pytest
import torch

from sadp_train.synthetic import write_synthetic

# One thread: the test machine has 2 cores shared with Rust builds; OpenMP spinning on a busy
# core makes 2 threads slower than 1 there.
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def small_set(tmp_path_factory):
    """12 episodes, 64 points per frame: fast to train on."""
    return write_synthetic(tmp_path_factory.mktemp("small-set"), episodes=12, points=64, seed=1)


@pytest.fixture(scope="session")
def set512(tmp_path_factory):
    """3 episodes with the runtime's 512 points per frame (export and parity)."""
    return write_synthetic(tmp_path_factory.mktemp("set512"), episodes=3, points=512, seed=2)
