"""Training: the typed top-level config (``config``), the loop (``trainer``) and checkpoints
(``checkpoint``). What an algorithm trains and how lives in ``marl_uav.algorithms``."""
