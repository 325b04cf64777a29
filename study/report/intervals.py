"""Intervals of the protocol tables: a crossed (two-way) bootstrap over trained seeds and evaluation layouts.

Every method, seed and region of one (task, regime) is scored on the same layouts, so a layout that is hard for
one is hard for the others: the layouts are one random factor shared by every cell, the trained seeds another.
A replicate resamples both with replacement, jointly: the seeds of each method (methods with the same seed list
draw the same resampled seeds, so identical methods differ by exactly 0), and the layout indices k, the same
resampled k for every method, seed and region. In the shared layout family layout k is one object layout in every
region, so k is drawn once per replicate; in the sealed family each region has its own layouts, so k is drawn per
region (still the same for every method and seed). Paired comparisons (a method's difference from DP + ARGUS, the
(b)-(e) ratio) are taken within each replicate, on the same layouts. :data:`REPLICATES` replicates from a fixed
generator seed, in numpy without Python loops over replicates; an interval is the replicates' 2.5-97.5 percentiles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["LEVEL", "METHOD_LINE", "REPLICATES", "RNG_SEED", "crossed_bootstrap", "episode_array", "percentile_interval"]

REPLICATES = 10_000
RNG_SEED = 0
LEVEL = 0.95

METHOD_LINE = ("Intervals (protocol tables): 95% percentile intervals of a crossed bootstrap, 10,000 replicates "
               "(numpy, generator seed 0), resampling the trained seeds and the evaluation layouts jointly with "
               "replacement: the same resampled layouts for every method, seed and region (the sealed layouts differ by "
               "region, so there per region, consistently across methods and seeds), so a method's difference from "
               "DP + ARGUS and the (b)-(e) ratio are paired on the same layouts.")


def episode_array(episodes: Sequence[Mapping], regions: Sequence[str], layouts_per_region: int) -> np.ndarray:
    """One results file's ``episodes`` (each with ``region``, ``k``, ``success``) -> ``[R, K]`` float successes,
    regions in the order given. ValueError unless every (region, k < K) is there exactly once."""
    out = np.full((len(regions), layouts_per_region), np.nan)
    index = {r: i for i, r in enumerate(regions)}
    for e in episodes:
        i, k = index.get(e["region"]), int(e["k"])
        if i is None or not 0 <= k < layouts_per_region:
            continue
        if not np.isnan(out[i, k]):
            raise ValueError(f"episodes must hold each (region, k) once; got ({e['region']}, {k}) twice")
        out[i, k] = float(bool(e["success"]))
    if np.isnan(out).any():
        gaps = [(regions[i], int(k)) for i, k in zip(*np.nonzero(np.isnan(out)))][:5]
        raise ValueError(f"episodes must hold every region {list(regions)} x k < {layouts_per_region}; missing {gaps}")
    return out


def crossed_bootstrap(arms: Mapping[str, np.ndarray], seed_keys: Mapping[str, tuple], shared_layouts: bool,
                      rng: np.random.Generator, replicates: int = REPLICATES) -> dict[str, np.ndarray]:
    """Per-region success rates of each arm under the crossed bootstrap.

    Args:
        arms: method -> ``[S, R, K]`` successes (0/1) of its S seeds in R regions at K layouts; every arm has the
            same R and K (the same episodes).
        seed_keys: method -> its seed list; arms with equal keys draw the same resampled seeds (and need the same S).
        shared_layouts: True when layout k is one layout in every region (the shared family): k drawn once per
            replicate; False (sealed): k drawn per region. Either way the same for every arm.
        rng: the generator (the caller's, so tables drawn one after another get independent draws).

    Returns: method -> ``[B, R]`` resampled rates (fractions), B = ``replicates``.
    """
    if not arms:
        raise ValueError("arms must hold at least one method's [S, R, K] successes; got none")
    shapes = {m: np.shape(x) for m, x in arms.items()}
    if any(len(s) != 3 or s[0] < 1 for s in shapes.values()) or len({s[1:] for s in shapes.values()}) != 1:
        raise ValueError(f"arms must be [S, R, K] arrays with one R and K; got {shapes}")
    if replicates < 1:
        raise ValueError(f"replicates must be >= 1; got {replicates}")
    _, R, K = next(iter(shapes.values()))
    size = (replicates,) if shared_layouts else (replicates, R)
    # integer counts of each layout / seed drawn, divided once at the end: sums are exact (all success -> exactly 1)
    v = rng.multinomial(K, np.full(K, 1.0 / K), size=size).astype(float)
    v = np.broadcast_to(v[:, None, :], (replicates, R, K)) if shared_layouts else v  # [B, R, K]
    w: dict[tuple, np.ndarray] = {}
    for m in sorted(arms, key=lambda m: (tuple(seed_keys[m]), m)):  # a fixed draw order: the report is reproducible
        key, S = tuple(seed_keys[m]), shapes[m][0]
        if key not in w:
            w[key] = rng.multinomial(S, np.full(S, 1.0 / S), size=replicates).astype(float)  # [B, S] seed counts
        elif w[key].shape[1] != S:
            raise ValueError(f"seed_keys: arms with the seeds {key} must have {w[key].shape[1]} seeds; {m} has {S}")
    return {m: np.einsum("bs,srk,brk->br", w[tuple(seed_keys[m])], np.asarray(x, float), v) / (shapes[m][0] * K)
            for m, x in arms.items()}


def percentile_interval(x: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """The central ``level`` interval of replicates ``x`` ``[B]`` (NaN-free; ValueError otherwise)."""
    x = np.asarray(x, float)
    if x.ndim != 1 or x.size == 0 or not np.isfinite(x).all():
        raise ValueError(f"x must be a non-empty finite [B] array of replicates; got shape {x.shape}")
    lo, hi = np.percentile(x, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)
