"""BenchMARL task class for ``formation_v0`` (``pip install -e '.[benchmarl]'``, its own venv).

BenchMARL 1.5 pins ``torchrl<0.12`` (the ``[torchrl]`` extra is 0.15), so it lives in a
separate venv.  The env is TorchRL's ``PettingZooWrapper`` over
``uuv_marl.parallel_env(..., flat_info=True)``: one group ``"uuv"`` of all vehicles,
continuous (3,) actions, the flat numeric infos (``reward_<term>``, ``tau_*``,
``failure_code``) as BenchMARL's info spec, and the env's global ``state()`` (all vehicles'
observations and the time fraction) as its state spec, which MAPPO's centralised critic reads
(IPPO's critic reads each vehicle's own observation only).  ``python -m
uuv_marl.integrations.benchmarl --help`` runs MAPPO/IPPO against the analytic law.

    >>> from benchmarl.algorithms import MappoConfig
    >>> from benchmarl.experiment import Experiment, ExperimentConfig
    >>> from benchmarl.models import MlpConfig
    >>> from uuv_marl.integrations.benchmarl import FormationTask
    >>> task = FormationTask("paper_v0", {"mode": "residual", "max_cycles": 500})
    >>> Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
    ...            model_config=MlpConfig.get_from_yaml(), seed=0,
    ...            config=ExperimentConfig.get_from_yaml()).run()  # doctest: +SKIP

``name`` is the scenario (``uuv_marl.list_scenarios()``); ``config`` holds the other
keyword arguments of :func:`uuv_marl.parallel_env` (``mode``, ``alpha``, ``controller``,
``max_cycles``, dotted scenario overrides such as ``duration``).
"""

from __future__ import annotations

from benchmarl.environments.common import TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from uuv_marl.envs.parallel import parallel_env

__all__ = ["FormationTask"]


def _keep(spec: Composite, groups, key: str) -> Composite:
    """``spec`` with only ``key`` left in every group (and no global ``state``)."""
    spec = spec.clone()
    for g in groups:
        for k in list(spec[g].keys()):
            if k != key:
                del spec[g][k]
    if "state" in spec.keys():
        del spec["state"]
    return spec


class FormationTask(TaskClass):
    """``formation_v0`` as a BenchMARL task (continuous actions only, no action mask)."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        if not continuous_actions:
            raise ValueError(
                "continuous_actions: formation_v0 has continuous (3,) actions only, got False"
            )
        if "flat_info" in self.config:
            raise ValueError("config: flat_info is always True for BenchMARL; remove it")
        name, config = self.name, dict(self.config)
        parallel_env(name, **config).close()  # bad scenario / config: fail here, by name

        def make() -> EnvBase:
            return PettingZooWrapper(
                parallel_env(name, flat_info=True, **config),
                categorical_actions=False,
                return_state=True,
                seed=seed,
                device=device,
            )

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        pz = env._env
        return pz.max_cycles if pz.max_cycles is not None else int(pz.batch.n_steps)

    def group_map(self, env: EnvBase):
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        return _keep(env.observation_spec, self.group_map(env), "observation")

    def info_spec(self, env: EnvBase) -> Composite:
        return _keep(env.observation_spec, self.group_map(env), "info")

    def state_spec(self, env: EnvBase):
        """The global ``state()`` (N·OBS_DIM + 1,): MAPPO's centralised critic input."""
        if "state" not in env.observation_spec.keys():
            return None
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_mask_spec(self, env: EnvBase):
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        return "uuv_marl"
