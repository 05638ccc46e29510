"""Adapters for third-party RL libraries (each imports its library lazily).

- :mod:`uuv_marl.integrations.rllib`: Ray RLlib (``pip install 'uuv-marl[rllib]'``): the
  batched Gymnasium vector env and the naive PettingZoo path registered with RLlib, the
  ``uuv-marl train --backend rllib`` trainer, its agent loader and the sampling benchmark.
"""
