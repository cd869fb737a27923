"""Research experiments that reproduce documented numbers, each
``python -m marl_uav.experiments.research.<name>``: ``generalisation`` (unseen layouts and
sizes), ``learning_check`` (a short run against its targets), ``proposal`` (MPPI with a
trained proposal), ``dagger_loss`` and ``teacher_labels`` (distillation's students). They
lived in ``marl_uav.bench``, whose old paths still run them.
"""
