"""Benches (the experiments layer): timings, each ``python -m marl_uav.bench.<name>``.

``throughput`` (training frames per second), ``env`` (env steps per second), ``sizes``
(the sizing study and its cost curves), ``startup``,
``onpolicy``, ``algorithms`` and ``labeller``; ``docs/benchmarks.md`` gives
their figures. The research experiments (``generalisation``, ``learning_check``,
``proposal``, ``dagger_loss``, ``teacher_labels``) are in ``marl_uav.experiments.research``;
their old paths here still run them.
"""
