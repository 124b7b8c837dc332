"""A run's size before it starts: frames and peak memory, and the refusal of a run that cannot fit."""

from __future__ import annotations

import logging
import os

from ..config import Text2RoomConfig
from ..errors import Text2RoomError

log = logging.getLogger("text2room")


def estimate_run(config: Text2RoomConfig, n_frames: int) -> dict:
    """Frames and peak memory (bytes) a run is expected to need: the fused mesh grows by about 0.12 faces per
    pixel and frame, about 500 bytes per face at the peak (measured on the default bedroom run: 242 frames at
    512², 7M faces, 3.3 GB)."""
    c = config.completion
    frames = n_frames + (c.max_poses * c.rounds if c.enabled else 0)
    faces = 0.12 * frames * config.camera.width * config.camera.height
    return {"frames": frames, "faces": faces, "bytes": 0.4e9 + 500.0 * faces}


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return float("inf")


def check_budget(config: Text2RoomConfig, n_frames: int, force: bool = False) -> dict:
    """Log the run's estimate; refuse (Text2RoomError) one that cannot fit in this machine's memory."""
    est = estimate_run(config, n_frames)
    have = _physical_memory()
    log.info("%d frames at %dx%d, about %.1f GB peak memory", est["frames"], config.camera.width,
             config.camera.height, est["bytes"] / 1e9)
    if est["bytes"] > 0.9 * have and not force:
        raise Text2RoomError(f"this run needs about {est['bytes'] / 1e9:.0f} GB ({est['frames']} frames at "
                             f"{config.camera.width}x{config.camera.height}) but the machine has {have / 1e9:.0f} GB: "
                             f"use fewer frames (trajectory.n_images) or smaller ones, or --force")
    return est
