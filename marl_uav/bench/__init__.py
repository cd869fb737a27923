"""Benches (the experiments layer): timings and checks, each ``python -m marl_uav.bench.<name>``.

``throughput`` (training frames per second), ``env`` (env steps per second), ``startup``,
``onpolicy``, ``algorithms``, ``generalisation``, ``learning_check``, ``labeller``,
``proposal`` and ``dagger_loss``; ``docs/benchmarks.md`` gives their figures.
"""
