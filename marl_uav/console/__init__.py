"""What a person at the terminal sees, below every other layer: the command line of the apps
before Hydra runs (``cli``: the curated ``--help``, mistyped options, one-line errors) and
what the long steps print (``progress``: tqdm bars on a terminal only, plain TorchRL logs).

Neither module imports torch, so ``--help`` and its checks stay fast.
"""
