"""Experiments: the apps that produce runs, on top of ``marl_uav.training``.

``train`` (``python -m marl_uav.train``), ``evaluate`` (``python -m marl_uav.evaluate``),
``quickstart`` (``make run``) and the research experiments in ``research``. The benches in
``marl_uav.bench`` belong to this layer too. What the runs mean (summaries, tables,
figures) is ``marl_uav.results``, the layer above. This ``__init__`` imports nothing, so
``--help`` stays fast.
"""
