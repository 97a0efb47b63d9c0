"""sadp-train: the Subgoal-Aware Diffusion Policy (Hu & Horii) in PyTorch.

Reads the training set written by `sadp-tui export` (DESIGN.md §4.5), trains SADP or one of its
ablations, and writes a policy bundle (§4.6) that the Rust runtime runs on ONNX Runtime. It also
exports the frozen text encoder (§4.7).
"""

__version__ = "0.1.0"
