"""Regret-prioritised scenario draws for mixed training (prioritised level replay).

Description
    :class:`PrioritizedSource` is a scenario source for
    :class:`~uuv_marl.rl.mixed_vec_env.MixedVecEnv` that replays the training draws on which
    the residual did worst *relative to its own base law*, the quantity the worst-case
    targets measure (``worst_disturbed_cost_vs_tuned``).  It follows prioritised level
    replay (Jiang, Grefenstette and Rocktäschel, "Prioritized Level Replay", ICML 2021):

    - Each slot N keeps a buffer of at most ``buffer_size`` draws (source seed → score,
      last time sampled).  The score of a draw is the **regret** of its latest training
      episode, ``cost / C_base − 1``, with ``C_base`` the base law's cost on the draw
      (:func:`~uuv_marl.rl.mixed_vec_env.base_law_cost`, the same ratio as model
      selection's ``cost_vs_base``); :class:`MixedVecEnv` reports it through
      :meth:`PrioritizedSource.record`.
    - A draw is a *replay* with probability ``replay_prob`` once the slot's buffer holds at
      least ``min_fill`` scored draws, else a fresh draw from the seed range (the plain
      :class:`~uuv_marl.rl.mixed_vec_env.DistributionSource` behaviour).
    - A replay picks buffer entry i with probability
      ``P_i = (1 − ρ)·h_i^(1/β) / Σ h^(1/β) + ρ·(c − C_i) / Σ (c − C)``, where ``h_i = 1 /
      rank_i`` (rank 1 = the highest regret), β = ``temperature``, ρ = ``staleness``, c
      the slot N's draw count and C_i the count when entry i was last drawn (stale
      entries get re-scored).
    - A full buffer evicts its lowest-regret entry.

    All randomness comes from the generator the VecEnv passes to :meth:`draw`, so the
    scenario sequence is a deterministic function of the VecEnv's seed (and of the scores,
    themselves deterministic).

Arguments
    ``dist``, ``seed_range``: as :class:`DistributionSource`.  ``replay_prob`` in [0, 1],
    ``buffer_size`` ≥ 1 per N, ``temperature`` > 0, ``staleness`` in [0, 1], ``min_fill``
    ≥ 1.

Version History
    v0: initial version (round 5 of the generalist, ``uuv-marl train --distribution D
    --set prioritized.replay_prob=0.5``).
"""

from __future__ import annotations

import numpy as np

from uuv_marl.rl.mixed_vec_env import DistributionSource
from uuv_marl.scenario import Scenario

__all__ = ["PrioritizedSource", "PRIORITIZED_DEFAULTS"]

#: Defaults of the ``prioritized`` hyperparameter block (PLR's rank prioritisation with
#: a milder temperature than the paper's 0.1, so that replays spread over many draws).
PRIORITIZED_DEFAULTS = {
    "replay_prob": 0.5,
    "buffer_size": 200,
    "temperature": 0.3,
    "staleness": 0.1,
    "min_fill": 20,
}


def _check(name: str, v: float, lo: float, hi: float, lo_open: bool = False) -> float:
    v = float(v)
    ok = np.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        rng = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
        raise ValueError(f"prioritized.{name} must be in {rng}, got {v!r}")
    return v


class PrioritizedSource(DistributionSource):
    """Fresh draws of ``dist`` on ``seed_range`` mixed with regret-prioritised replays of
    earlier draws (module doc)."""

    wants_regret = True

    def __init__(
        self,
        dist,
        seed_range: tuple[int, int],
        replay_prob: float = PRIORITIZED_DEFAULTS["replay_prob"],
        buffer_size: int = PRIORITIZED_DEFAULTS["buffer_size"],
        temperature: float = PRIORITIZED_DEFAULTS["temperature"],
        staleness: float = PRIORITIZED_DEFAULTS["staleness"],
        min_fill: int = PRIORITIZED_DEFAULTS["min_fill"],
    ):
        super().__init__(dist, seed_range)
        self.replay_prob = _check("replay_prob", replay_prob, 0.0, 1.0)
        self.buffer_size = int(_check("buffer_size", buffer_size, 1, 1e9))
        self.temperature = _check("temperature", temperature, 0.0, 1e9, lo_open=True)
        self.staleness = _check("staleness", staleness, 0.0, 1.0)
        self.min_fill = int(_check("min_fill", min_fill, 1, 1e9))
        #: per N: {source seed: [regret, draw count when last drawn]}
        self.buffers: dict[int, dict[int, list[float]]] = {}
        self.counts: dict[int, int] = {}
        self.n_replays = 0
        self.n_fresh = 0

    # ------------------------------------------------------------------ sampling
    def replay_probabilities(self, n_vehicles: int) -> tuple[list[int], np.ndarray]:
        """The buffer's seeds for slot N and their replay probabilities P_i (module doc)."""
        buf = self.buffers.get(int(n_vehicles), {})
        seeds = list(buf)
        if not seeds:
            return seeds, np.zeros(0)
        scores = np.array([buf[s][0] for s in seeds])
        order = np.argsort(-scores, kind="stable")  # rank 1 = highest regret
        rank = np.empty(len(seeds))
        rank[order] = np.arange(1, len(seeds) + 1)
        h = (1.0 / rank) ** (1.0 / self.temperature)
        p = (1.0 - self.staleness) * h / h.sum()
        if self.staleness > 0.0:
            c = self.counts.get(int(n_vehicles), 0)
            stale = c - np.array([buf[s][1] for s in seeds], dtype=float)
            p = p + self.staleness * (
                stale / stale.sum() if stale.sum() > 0 else np.full(len(seeds), 1 / len(seeds))
            )
        return seeds, p / p.sum()

    def draw(self, rng: np.random.Generator, n_vehicles: int) -> tuple[Scenario, int]:
        n = int(n_vehicles)
        self.counts[n] = self.counts.get(n, 0) + 1
        buf = self.buffers.setdefault(n, {})
        if len(buf) >= self.min_fill and rng.random() < self.replay_prob:
            seeds, p = self.replay_probabilities(n)
            seed = seeds[int(rng.choice(len(seeds), p=p))]
            self.n_replays += 1
            sc = self.dist.sample(seed, n_vehicles=n)
        else:
            self.n_fresh += 1
            sc, seed = super().draw(rng, n)  # a fresh draw, as DistributionSource
        if seed in buf:  # always true for a replay
            buf[seed][1] = self.counts[n]
        return sc, seed

    def record(self, n_vehicles: int, seed: int, regret: float) -> None:
        """Score draw ``seed`` of slot N with the regret of its latest episode."""
        n, seed = int(n_vehicles), int(seed)
        regret = float(regret) if np.isfinite(regret) else 1e6  # a blow-up: replay it
        buf = self.buffers.setdefault(n, {})
        if seed in buf:
            buf[seed][0] = regret
            return
        buf[seed] = [regret, self.counts.get(n, 0)]
        if len(buf) > self.buffer_size:  # evict the lowest regret (maybe the new entry)
            del buf[min(buf, key=lambda s: buf[s][0])]

    # ------------------------------------------------------------------ reporting
    def stats(self) -> dict:
        """Replay counts and the buffers' regret quantiles (recorded in config.json)."""
        scores = np.array([v[0] for b in self.buffers.values() for v in b.values()])
        q = (
            {k: float(np.quantile(scores, x)) for k, x in (("p50", 0.5), ("p90", 0.9), ("max", 1))}
            if scores.size
            else {}
        )
        return {
            "replays": self.n_replays,
            "fresh": self.n_fresh,
            "buffered": int(scores.size),
            "regret": q,
        }

    def describe(self) -> dict:
        return {
            "kind": "prioritized",
            "name": self.name,
            "seed_range": list(self.seed_range),
            "replay_prob": self.replay_prob,
            "buffer_size": self.buffer_size,
            "temperature": self.temperature,
            "staleness": self.staleness,
            "min_fill": self.min_fill,
        }
