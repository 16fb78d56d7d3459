"""Seed ranges of the embedded houses: train on one, evaluate on the other (no house in both)."""

from __future__ import annotations

TRAIN_SEEDS = range(0, 10_000)
"""``procgen:0`` .. ``procgen:9999``: detector training data, tuning."""
VALIDATION_SEEDS = range(100_000, 101_000)
"""``procgen:100000`` .. ``procgen:100999``: evaluation episodes."""
