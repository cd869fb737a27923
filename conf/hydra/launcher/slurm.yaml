# The sweep as a Slurm job array through Hydra's submitit launcher
# (pip install -e '.[cluster]'); run from a login node:
#   python -m marl_uav.train -m experiment=paper_figs budget=full hydra/launcher=slurm \
#     hydra.launcher.partition=gpu
# Every job is one run; its directory is the sweep's subdir, as with joblib.
defaults:
  - submitit_slurm
  - _self_

# Slurm's time limit per job in minutes (a run killed by it resumes with
# `python -m marl_uav.train resume=true hydra.run.dir=<its directory>`)
timeout_min: 1440
# CPU cores per job (the env batch and the updates run on them)
cpus_per_task: 4
# GPUs per job (0: CPU only; device=auto picks CUDA when there is one)
gpus_per_node: 1
# tasks per job: one run is one process
tasks_per_node: 1
# memory per job in GB (the replay buffer of the full budget is a few GB)
mem_gb: 32
# nodes per job
nodes: 1
# partition to submit to (null: the cluster's default)
partition: null
# array jobs running at once
array_parallelism: 64
# shell lines run in the job before Python starts: one OpenMP thread per reserved core
setup:
  - export OMP_NUM_THREADS=${hydra.launcher.cpus_per_task}
  - export MKL_NUM_THREADS=${hydra.launcher.cpus_per_task}
