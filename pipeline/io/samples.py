"""Checks on measured samples that a file format cannot express: a clipped (saturated) channel.

A sensor or data-acquisition channel that saturates writes its limit for every sample beyond it: a flat top,
the distribution piled at one value at the edge of the record. Noise, and a quantised sensor holding one
position, never pile up at the *extreme* value more than at the value next to it; clipping always does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_CLIPPED_SAMPLES = 20      # fewer samples at the extreme than this are a few noise peaks, not a flat top
PILE_RATIO = 5.0              # clipped: at least this many times as many samples at the extreme as next to it


@dataclass(frozen=True)
class FlatTop:
    """A channel clipped at ``value`` (in the channel's units): ``count`` samples exactly there, ``neighbour``
    at the next distinct value inward, ``fraction`` of all samples at the extreme."""

    value: float
    count: int
    neighbour: int
    fraction: float


def flat_top(values: np.ndarray, significant_digits: int | None = None) -> FlatTop | None:
    """The clipped end of ``values`` (1-D, finite), the more piled one if both are; ``None`` when neither end
    holds at least :data:`MIN_CLIPPED_SAMPLES` samples and :data:`PILE_RATIO` times the count of the next
    distinct value inward. ``significant_digits``: compare the samples rounded to that many digits of their
    largest magnitude (for files stored with lossy compression, which can split one clipped level into two
    neighbouring values); None: as stored."""
    values = np.asarray(values, dtype=float).ravel()
    if significant_digits is not None:
        scale = float(np.max(np.abs(values))) if values.size else 0.0
        if scale == 0.0:
            return None
        step = 10.0 ** (math.floor(math.log10(scale)) - (significant_digits - 1))
        values = np.round(values / step) * step
    if values.size < 2 * MIN_CLIPPED_SAMPLES:
        return None
    levels, counts = np.unique(values, return_counts=True)
    if levels.size < 2:
        return None
    found = []
    for extreme, inner in ((-1, -2), (0, 1)):
        count, neighbour = int(counts[extreme]), int(counts[inner])
        if count >= MIN_CLIPPED_SAMPLES and count >= PILE_RATIO * neighbour:
            found.append(FlatTop(float(levels[extreme]), count, neighbour, count / values.size))
    return max(found, key=lambda f: f.count) if found else None
