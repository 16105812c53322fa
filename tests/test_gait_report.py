"""benchmarks/gait_report.py: its gait statistics, on made-up contacts, angles and roll with known answers, and its
GIFs (the committed ones included) of at most 1 MB."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from sweep_helpers import ROOT

import gae_envs  # noqa: F401

sys.path.insert(0, str(ROOT / "benchmarks"))  # the benchmark scripts are not a package
from gait_report import MAX_GIF_BYTES, encode_gif, gait_stats


def test_gait_stats_known_answers():
    model = gym.make("GaeTARS-v0").unwrapped.model  # type: ignore[attr-defined]
    # 4 steps, 4 blocks in the layout's order: outer left, inner left, inner right, outer right
    touching = np.array([[1, 0, 0, 0], [0, 0, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0]], dtype=bool)
    angles = np.zeros((4, model.njnt - 1))
    angles[:, 1] = np.radians([10.0, -10.0, 10.0, -10.0])  # inner left swings with a std of exactly 10°
    rolls = np.sin(np.radians([5.0, -5.0, 15.0, -15.0]))  # |lean| 5, 5, 15, 15: mean 10°
    stats = gait_stats(model, touching, angles, rolls)
    assert list(stats["contact_fraction"]) == [
        "block_outer_left",
        "block_inner_left",
        "block_inner_right",
        "block_outer_right",
    ]
    assert list(stats["contact_fraction"].values()) == [0.5, 0.25, 0.0, 0.0]
    assert stats["flight_fraction"] == 0.5  # steps 2 and 4: no block on the floor
    assert stats["hinge_swing_deg"]["hinge_inner_left"] == pytest.approx(10.0)
    assert stats["hinge_swing_deg"]["hinge_outer_left"] == 0.0
    assert stats["roll_deg"] == pytest.approx(10.0)


def test_gif_fits_its_budget_with_fewer_colours_then_fewer_frames(tmp_path):
    """Frames that do not fit are encoded with fewer colours, then every second frame shown twice as long (the
    same simulated time); frames that fit keep every frame."""
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(40)]  # noise: barely compresses
    whole = encode_gif(frames, 50.0)
    assert len(whole) <= MAX_GIF_BYTES
    (tmp_path / "whole.gif").write_bytes(whole)
    with Image.open(tmp_path / "whole.gif") as image:
        assert image.n_frames == 40 and image.info["duration"] == 50 and image.info["loop"] == 0
    small = encode_gif(frames, 50.0, max_bytes=60_000)
    assert len(small) <= 60_000
    (tmp_path / "small.gif").write_bytes(small)
    with Image.open(tmp_path / "small.gif") as image:
        n_frames = image.n_frames
        assert n_frames < 40 and n_frames * image.info["duration"] == 40 * 50
    with pytest.raises(ValueError, match="fits in 100 bytes"):
        encode_gif(frames, 50.0, max_bytes=100)


def test_committed_gifs_are_at_most_1_mb():
    gifs = sorted((ROOT / "benchmarks" / "results").rglob("*.gif"))
    assert gifs  # the gait GIFs are found
    assert {str(gif.relative_to(ROOT)): gif.stat().st_size for gif in gifs if gif.stat().st_size > 1_000_000} == {}
