"""Distil the generalist ensemble into one policy (agents/generalist/README.md, "Round 19b").

Usage (from the repository root; ~22 min on 2 cores with the defaults):

    python agents/generalist/scripts/distill.py --out runs/D19 [--teacher agents/generalist]
        [--draws 200] [--distributions D1,D2,...] [--stride 5] [--epochs 40]
        [--dagger-rounds 1 | --no-dagger] [--net-arch 128,128] [--w-floor 0.02]

The student is a copy of the teacher's member 0 (its PPO network and observation
normaliser; with ``--net-arch`` a fresh actor of that size and member 0's normaliser);
its deterministic action is trained to equal the ensemble's mean clipped action ā on the
32 gate features (the gate, envelope and holds act after it, unchanged).

1. **Behaviour cloning**: the ensemble drives ``--draws`` training draws from 90 000
   (episode seeds 0, 1), split evenly over ``--distributions`` (default ``mixed_v1``);
   every ``--stride``-th step of every vehicle is a sample (features, ā, weight w = g·h + floor, ``--w-floor`` 0.02 by default, h = ρ hold ×
   settle hold).
2. **DAgger** (``--dagger-rounds``, default one): the student drives the next ``--draws``
   draws, the ensemble labels the states it visits, the samples are added and the fit
   repeated from the current weights.

``--net-arch`` gives the student a fresh actor of another size (round 20) instead of member
0's weights; ``--w-floor`` sets the weight floor.

Writes ``OUT/`` as a gated residual agent directory (``best_model.zip``, the normaliser,
``config.json``, ``base_gains.json``; ``uuv-marl evaluate --agent OUT`` loads it) and
``OUT/distill.json`` (data sizes, the weighted fit error on a held-out 5 %, wall times).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time

import numpy as np

DIST = "mixed_v1"  # the default data distribution (D19)
DRAW0 = 90_000  # inside the training range 0-99 999 (agents/generalist/README.md)
EPISODE_SEEDS = (0, 1)
W_FLOOR = 0.02


class _Recorder:
    """Wraps the acting policy's ``_action``: stores (features, teacher's ā, weight) of
    every ``stride``-th call."""

    def __init__(self, actor, teacher, stride: int, w_floor: float = W_FLOOR):
        from uuv_marl.rl import gated as G

        self.G, self.actor, self.teacher, self.stride = G, actor, teacher, stride
        self.w_floor = w_floor
        self.k = 0
        self.X, self.Y, self.W = [], [], []
        self._act = actor._action
        actor._action = self

    def __call__(self, feat: np.ndarray) -> np.ndarray:
        a = self._act(feat)
        if self.k % self.stride == 0:
            label = a if self.actor is self.teacher else self.teacher._action(feat)
            # the ρ hold reads obs[:, 0:7], which the features keep at the same indices
            h = self.G.hold_factor(feat, self.actor.cfg) * self.actor.state.settle
            w = feat[:, -1] * h + self.w_floor
            ok = np.isfinite(feat).all(axis=1) & np.isfinite(label).all(axis=1)
            self.X.append(feat[ok].astype(np.float32))
            self.Y.append(np.asarray(label, dtype=np.float32)[ok])
            self.W.append(w[ok].astype(np.float32))
        self.k += 1
        return a

    def restore(self) -> None:
        self.actor._action = self._act

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.concatenate(self.X), np.concatenate(self.Y), np.concatenate(self.W)


def collect(actor, teacher, gains_data: dict, draws: list[tuple[str, int]], stride: int,
            progress: bool = True, w_floor: float = W_FLOOR):  # fmt: skip
    """Roll ``actor`` out on the (distribution, seed) draws; returns (features, ā labels,
    weights)."""
    from tqdm.auto import tqdm

    from uuv_marl.distribution import load_distribution
    from uuv_marl.rl.episodes import run_episodes
    from uuv_marl.rl.tune import gains_from_json

    dists = {name: load_distribution(name) for name in {d for d, _ in draws}}
    rec = _Recorder(actor, teacher, stride, w_floor)
    try:
        for name, s in tqdm(draws, desc="rollouts", unit="draw", disable=not progress):
            sc = dists[name].sample(s)
            rec.k = 0
            run_episodes(sc, list(EPISODE_SEEDS), actor, gains=gains_from_json(sc, gains_data))
    finally:
        rec.restore()
    return rec.arrays()


def fit(student, vn, X, Y, W, epochs: int, seed: int = 0) -> dict:
    """Weighted MSE of the student's deterministic action against Y (features X, raw;
    normalised with ``vn``); 5 % held out.  Returns the fit report."""
    import torch as th

    pol = student.policy
    Xn = vn.normalize_obs(X).astype(np.float32)
    rng = np.random.default_rng(seed)
    idx = rng.permutation(len(X))
    n_val = max(1, len(X) // 20)
    val, tr = idx[:n_val], idx[n_val:]
    params = list(pol.mlp_extractor.policy_net.parameters()) + list(pol.action_net.parameters())
    opt = th.optim.Adam(params, lr=1e-3)
    batch = 8192
    steps = epochs * max(1, len(tr) // batch)
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
    Xt, Yt, Wt = (th.as_tensor(a) for a in (Xn, Y, W))
    th.manual_seed(seed)

    def forward(x):
        f = pol.extract_features(x, pol.pi_features_extractor)
        return pol.action_net(pol.mlp_extractor.forward_actor(f))

    def loss_on(ix):
        with th.no_grad():
            err = (forward(Xt[ix]) - Yt[ix]).square().sum(dim=1)
            return float((err * Wt[ix]).sum() / Wt[ix].sum())

    before = loss_on(th.as_tensor(val))
    pol.set_training_mode(True)
    for _ in range(epochs):
        perm = th.as_tensor(rng.permutation(tr))
        for j in range(0, len(perm) - batch + 1, batch):
            ix = perm[j : j + batch]
            err = (forward(Xt[ix]) - Yt[ix]).square().sum(dim=1)
            loss = (err * Wt[ix]).sum() / Wt[ix].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    pol.set_training_mode(False)
    after = loss_on(th.as_tensor(val))
    # the same measure for the teacher's labels' own scale: E_w |ā|²
    scale = float((Y[val] ** 2).sum(axis=1) @ W[val] / W[val].sum())
    return {"samples": int(len(X)), "val_samples": int(n_val), "val_wmse_before": before,
            "val_wmse_after": after, "val_w_mean_sq_label": scale, "epochs": epochs}  # fmt: skip


def fresh_student(model, arch: list[int], seed: int = 0) -> None:
    """Replace ``model``'s policy by a freshly initialised one whose actor has the layers
    ``arch`` (the critic, activation and the rest of member 0's policy kwargs kept), so that
    ``model.save`` / ``PPO.load`` rebuild the new size."""
    import torch as th

    kw = dict(model.policy_kwargs)
    kw["net_arch"] = {**kw["net_arch"], "pi": list(arch)}
    th.manual_seed(seed)
    model.policy_kwargs = kw
    model.policy = model.policy_class(model.observation_space, model.action_space,
                                      model.lr_schedule, **kw).to(model.device)  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="output agent directory")
    p.add_argument("--teacher", default="agents/generalist", help="ensemble agent directory")
    p.add_argument("--draws", type=int, default=200, help="draws per round (default 200)")
    p.add_argument("--distributions", default=DIST,
                   help="comma-separated data distributions, the draws split evenly "
                   f"(default {DIST})")  # fmt: skip
    p.add_argument("--stride", type=int, default=5, help="sample every n-th step (default 5)")
    p.add_argument("--epochs", type=int, default=40, help="fit epochs per round (default 40)")
    p.add_argument("--dagger-rounds", type=int, default=1,
                   help="DAgger rounds after the cloning round (default 1)")  # fmt: skip
    p.add_argument("--no-dagger", action="store_true", help="behaviour cloning only (= 0 rounds)")
    p.add_argument("--net-arch", default=None,
                   help="the student's policy layers, e.g. 128,128: a fresh network of that "
                   "size (seed 0) instead of member 0's weights (default: member 0's)")  # fmt: skip
    p.add_argument(
        "--w-floor",
        type=float,
        default=W_FLOOR,
        help=f"weight floor added to the applied share g·h (default {W_FLOOR})",
    )
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    for name in ("draws", "stride", "epochs"):
        if getattr(a, name) < 1:
            p.error(f"--{name} must be >= 1, got {getattr(a, name)}")
    if a.dagger_rounds < 0:
        p.error(f"--dagger-rounds must be >= 0, got {a.dagger_rounds}")
    if not (np.isfinite(a.w_floor) and a.w_floor > 0):
        p.error(f"--w-floor must be a finite number > 0, got {a.w_floor}")
    arch = None
    if a.net_arch is not None:
        try:
            arch = [int(x) for x in a.net_arch.split(",")]
        except ValueError:
            arch = []
        if not arch or min(arch) < 1:
            p.error(f"--net-arch must be comma-separated layer sizes >= 1, got {a.net_arch!r}")
    rounds = 0 if a.no_dagger else a.dagger_rounds

    import torch as th
    from stable_baselines3 import PPO

    from uuv_marl.rl import agent_files as AF
    from uuv_marl.rl.evaluate import load_agent
    from uuv_marl.rl.gated import GatedPolicy

    th.set_num_threads(int(os.environ.get("UUV_TORCH_THREADS", "2")))
    t0 = time.time()
    teacher, info = load_agent(a.teacher)
    if info.get("kind") != "ensemble":
        p.error(f"--teacher {a.teacher}: not an ensemble agent")
    m0 = os.path.join(a.teacher, info["members"][0])
    student_model = PPO.load(AF.model_zip(m0), device="cpu")
    if arch is not None:
        fresh_student(student_model, arch)
    vn = teacher.members[0].vn
    student = GatedPolicy(student_model, vn, teacher.cfg)
    gains = info["base_gains"]
    dists = a.distributions.split(",")
    per = a.draws // len(dists)
    if per < 1:
        p.error(f"--draws {a.draws} is fewer than the {len(dists)} distributions")

    def seeds(k: int) -> range:  # round k's draw seeds, the same for every distribution
        return range(DRAW0 + k * per, DRAW0 + (k + 1) * per)

    def draws(k: int) -> list[tuple[str, int]]:  # round k's draws: per distribution in turn
        return [(d, s) for s in seeds(k) for d in dists]

    report: dict = {"teacher": a.teacher, "student_init": m0 if arch is None else f"fresh {arch}",
                    "distributions": dists, "episode_seeds": list(EPISODE_SEEDS),
                    "stride": a.stride, "w_floor": a.w_floor, "rounds": []}  # fmt: skip
    X, Y, W = collect(teacher, teacher, gains, draws(0), a.stride, not a.no_progress, a.w_floor)
    t1 = time.time()
    rep = fit(student_model, vn, X, Y, W, a.epochs)
    report["rounds"].append({"kind": "behaviour cloning", "draws": [seeds(0)[0], seeds(0)[-1]],
                             "collect_s": t1 - t0, "fit_s": time.time() - t1, **rep})  # fmt: skip
    print(json.dumps(report["rounds"][-1]), flush=True)
    for k in range(1, rounds + 1):
        t2 = time.time()
        X2, Y2, W2 = collect(student, teacher, gains, draws(k), a.stride, not a.no_progress,
                             a.w_floor)  # fmt: skip
        X, Y, W = np.concatenate([X, X2]), np.concatenate([Y, Y2]), np.concatenate([W, W2])
        t3 = time.time()
        rep = fit(student_model, vn, X, Y, W, a.epochs, seed=k)
        report["rounds"].append({"kind": "DAgger", "draws": [seeds(k)[0], seeds(k)[-1]],
                                 "collect_s": t3 - t2, "fit_s": time.time() - t3, **rep})  # fmt: skip
        print(json.dumps(report["rounds"][-1]), flush=True)
    os.makedirs(a.out, exist_ok=True)
    student_model.save(os.path.join(a.out, "best_model.zip"))
    shutil.copy(os.path.join(m0, "best_model_vecnormalize.pkl"), a.out)
    with open(os.path.join(m0, AF.CONFIG)) as f:
        cfg = json.load(f)
    cfg["agent"] = teacher.cfg.to_dict()
    cfg["base_gains"] = "base_gains.json"
    with open(os.path.join(a.out, "base_gains.json"), "w") as f:
        json.dump(gains, f, indent=1)
    cfg["distilled"] = {"from": a.teacher, "script": "agents/generalist/scripts/distill.py",
                        "command": " ".join(sys.argv)}  # fmt: skip
    with open(os.path.join(a.out, AF.CONFIG), "w") as f:
        json.dump(cfg, f, indent=1)
    report["wall_time_s"] = time.time() - t0
    with open(os.path.join(a.out, "distill.json"), "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {a.out} ({report['wall_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
