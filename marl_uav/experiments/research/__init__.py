"""Research experiments that reproduce documented numbers, each
``python -m marl_uav.experiments.research.<name>``: ``generalisation`` (unseen layouts and
sizes), ``learning_check`` (a short run against its targets), ``proposal`` (MPPI with a
trained proposal), ``dagger_loss`` and ``teacher_labels`` (distillation's students),
``teacher_draws``, ``dagger_polish`` and ``label_error`` (a DAgger student against its
teacher: the teacher's noise, more updates, labels it never saw) and ``sizes`` (the sizing
study). The first ones lived in ``marl_uav.bench``, whose old paths still run them.
"""
