"""The devices prosky runs on, checked before any tensor is made there."""

from __future__ import annotations

import torch


def checked_device(device: str | torch.device) -> torch.device:
    """``device`` as a torch.device prosky can run on: cpu, or a CUDA device this machine has; otherwise a
    ValueError beginning with "device:" that names the rule."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as e:
        raise ValueError(f"device: {e}") from e
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device: {str(device)!r} is a {dev.type} device; prosky runs on cpu or cuda")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: CUDA is not available on this machine")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ValueError(f"device: {str(device)!r}, but this machine has {torch.cuda.device_count()} CUDA "
                         "device(s)")
    return dev
