# Two jobs side by side on this machine, each in its own loky process (Hydra's joblib
# launcher). Loky starts every worker with OMP_NUM_THREADS (and MKL_, OPENBLAS_ ...) set to
# cpu_count() // n_jobs unless the parent environment sets it, so on a 2-core machine each
# job gets 1 OpenMP thread; `OMP_NUM_THREADS=1 python -m marl_uav.train -m ...` pins it
# anywhere. (hydra.job.env_set would come too late: the worker imports torch first.)
defaults:
  - joblib
  - _self_

# jobs running at once
n_jobs: 2
# one process per job (a job is CPU-bound torch code; threads would share the GIL)
prefer: processes
# prints a line per finished job when > 0
verbose: 1
