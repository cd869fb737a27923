"""The sizing study and its cost curves: ``python -m marl_uav.bench.sizes [--cost]``.

The study lives in ``marl_uav.experiments.research.sizes`` (its docstring gives the
options); this path runs it.
"""

if __name__ == "__main__":
    import runpy

    runpy.run_module("marl_uav.experiments.research.sizes", run_name="__main__", alter_sys=True)
