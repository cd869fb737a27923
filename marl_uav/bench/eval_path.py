"""Removed: the old evaluation loop this bench timed is now a test reference
(``tests/test_eval_env.py``, ``old_run_episodes``); the bench as measured in
docs/benchmarks.md is ``git show 66e3488:marl_uav/bench/eval_path.py``."""

if __name__ == "__main__":
    import sys

    sys.exit(
        "[bench] marl_uav.bench.eval_path was removed: its reference loop lives in "
        "tests/test_eval_env.py; the bench as measured: "
        "`git show 66e3488:marl_uav/bench/eval_path.py`"
    )
