"""BenchMARL integration (``pip install -e '.[benchmarl]'``, its own venv).

- :class:`~uuv_marl.integrations.benchmarl.task.FormationTask`: ``formation_v0`` as a
  BenchMARL task;
- :mod:`~uuv_marl.integrations.benchmarl.run`: a MAPPO/IPPO experiment with the residual
  action, evaluated against the analytic law on the same episodes;
- ``python -m uuv_marl.integrations.benchmarl --help``: the command line of ``run``.
"""

from uuv_marl.integrations.benchmarl.task import FormationTask

__all__ = ["FormationTask"]
