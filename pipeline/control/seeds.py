"""Statistics over training seeds, and the stated rule that picks the seed whose policy is exported.

One seed of an RL training is no evidence: the same configuration trained with another seed may give another
policy. Each metric over the seeds is summarised by its median, the interquartile mean (IQM, the mean of the
middle 50 %; Agarwal et al., "Deep RL at the edge of the statistical precipice", 2021) and a percentile bootstrap
interval of the median (``scipy.stats.bootstrap``, 95 % by default). With fewer than three seeds (or identical
values) the interval is not defined and given as the median itself (``ci_low = ci_high = median``, with
``n_seeds`` saying why).

Export rule (``train.seeds.export``):

- ``median`` (default): among the seeds whose selected checkpoint passed every deployment gate -- all seeds
  when none passed --, the one whose ``train.seeds.rank_metric`` is the median; for an even number the lower
  of the two middle ones (the conservative choice). Never silently the best seed.
- ``first``: the first seed (``cfg.seed``), whatever the others did; the others only contribute statistics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy import stats

from omegaconf import OmegaConf

from pipeline.settings import group
from pipeline.settings.train import SeedsConfig


@dataclass(frozen=True)
class SeedSettings:
    """``count`` seeds ``seed, seed + 1, ...``; ``export`` rule; ``rank_metric`` (a key of the per-seed
    metrics; ``None``: the caller's default, the train stage's linear reduction at the reference frequency) for
    the ``median`` rule; ``confidence`` level and ``resamples`` of the bootstrap interval."""

    count: int = 1
    export: str = "median"
    rank_metric: str | None = None
    confidence: float = 0.95
    resamples: int = 2000

    @classmethod
    def from_config(cls, node, actuator_set: str | None = None) -> "SeedSettings":
        """From ``train.seeds`` (a mapping, a DictConfig or the typed :class:`~pipeline.settings.train.SeedsConfig`;
        the schema checks every value with the key named, keys not given take its defaults);
        ``count_by_set[actuator_set]``, where given, overrides ``count``."""
        if node is None:
            return cls()
        defaults = {"count": cls.count, "export": cls.export, "rank_metric": cls.rank_metric,
                    "confidence": cls.confidence, "resamples": cls.resamples, "count_by_set": {}}
        if not isinstance(node, SeedsConfig):
            plain = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else dict(node)
            node = {**defaults, **plain}
        settings = group(node, SeedsConfig, "train.seeds")
        count = settings.count_by_set.get(actuator_set, settings.count) if actuator_set else settings.count
        return cls(int(count), str(settings.export), settings.rank_metric, float(settings.confidence),
                   int(settings.resamples))


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % (``scipy.stats.trim_mean`` with 25 % cut each side)."""
    return float(stats.trim_mean(np.asarray(values, dtype=float), 0.25))


def seed_statistics(values: Sequence[float], confidence: float = 0.95, resamples: int = 2000,
                    seed: int = 0) -> dict:
    """``{median, iqm, ci_low, ci_high, n_seeds}`` of one metric over seeds (non-finite values are dropped;
    all of them dropped gives NaN entries). The interval is the percentile bootstrap of the median."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        nan = float("nan")
        return {"median": nan, "iqm": nan, "ci_low": nan, "ci_high": nan, "n_seeds": 0}
    median = float(np.median(x))
    low = high = median
    if x.size >= 3 and np.ptp(x) > 0:
        result = stats.bootstrap((x,), np.median, confidence_level=confidence, n_resamples=resamples,
                                 method="percentile", random_state=np.random.default_rng(seed))
        low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    return {"median": median, "iqm": iqm(x), "ci_low": low, "ci_high": high, "n_seeds": int(x.size)}


def seeds_summary(per_seed: Sequence[Mapping[str, float]], keys: Sequence[str], settings: SeedSettings) -> dict:
    """``{key: seed_statistics}`` for every key in ``keys`` present in any seed's metrics."""
    out = {}
    for key in keys:
        values = [m[key] for m in per_seed if isinstance(m.get(key), (int, float)) and not isinstance(m.get(key), bool)]
        if values:
            out[key] = seed_statistics(values, settings.confidence, settings.resamples)
    return out


def exported_seed(per_seed: Sequence[Mapping], settings: SeedSettings) -> tuple[int, str]:
    """Index into ``per_seed`` of the seed to export and the reason, by ``settings.export`` (module docstring).
    Each entry may carry ``selected_passes_gates`` (bool) and must carry ``settings.rank_metric`` for ``median``."""
    if not per_seed:
        raise ValueError("no seeds to choose from")
    if settings.export == "median" and settings.rank_metric is None and len(per_seed) > 1:
        raise ValueError("the median rule needs a rank_metric")
    if settings.export == "first" or len(per_seed) == 1:
        return 0, "first seed" if len(per_seed) > 1 else "only seed"
    passing = [i for i, m in enumerate(per_seed) if m.get("selected_passes_gates") is True]
    pool = passing or list(range(len(per_seed)))
    missing = [i for i in pool if not np.isfinite(per_seed[i].get(settings.rank_metric, np.nan))]
    if missing:
        raise ValueError(f"seed metric {settings.rank_metric!r} missing for seeds {missing} (train.seeds.rank_metric)")
    ranked = sorted(pool, key=lambda i: (per_seed[i][settings.rank_metric], i))
    chosen = ranked[(len(ranked) - 1) // 2]
    scope = f"{len(passing)} of {len(per_seed)} seeds passing the gates" if passing else \
        f"all {len(per_seed)} seeds (none passed the gates)"
    return chosen, f"median {settings.rank_metric} among {scope} (lower middle for an even count)"


def curve_band(curves: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, lowest and highest value over the seeds at each point of their curves (training curves: one value
    per episode's worth of steps), over the points all seeds have; each (n_points,). With 3-5 seeds the band is the
    seeds' range, not a confidence interval."""
    if not curves:
        raise ValueError("no curves to summarise")
    n = min(len(c) for c in curves)
    values = np.array([np.asarray(c[:n], dtype=float) for c in curves]).reshape(len(curves), n)
    return np.median(values, axis=0), values.min(axis=0), values.max(axis=0)
