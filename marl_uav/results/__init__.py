"""Results, the top layer: run folders read back as data, and what is drawn from them.

``runs`` (finding and loading run folders, summaries with confidence intervals),
``plots`` (``python -m marl_uav.results.plots``: figures and ``summary.csv``), ``claims``
(the paper's claims checked against a summary), ``tuning``
(``python -m marl_uav.results.tuning``: a tuning sweep's settings ranked) and
``generalisation_plot`` (the generalisation bench's figure). Nothing below imports these.
"""
