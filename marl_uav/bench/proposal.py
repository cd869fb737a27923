"""Moved: ``python -m marl_uav.experiments.research.proposal`` (this old path runs it)."""

if __name__ == "__main__":
    import runpy
    import sys

    NEW = "marl_uav.experiments.research.proposal"
    print(f"[bench] marl_uav.bench.proposal moved: python -m {NEW}", file=sys.stderr)
    runpy.run_module(NEW, run_name="__main__", alter_sys=True)
