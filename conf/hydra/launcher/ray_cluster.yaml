# The sweep as Ray tasks through Hydra's Ray launcher (pip install -e '.[ray]'; it needs
# cloudpickle<3, so it lives in its own extra). address null starts a local Ray on this
# machine; on a cluster pass hydra.launcher.ray.init.address=auto from a node of it.
defaults:
  - ray
  - _self_

ray:
  # arguments of ray.init
  init:
    # null: a local Ray instance; auto: the running cluster; or ray://host:port
    address: null
    # environment of every Ray worker, set before it starts (and so before torch loads)
    runtime_env:
      env_vars:
        OMP_NUM_THREADS: "1"
        MKL_NUM_THREADS: "1"
  # resources of each job (ray.remote options); Ray runs as many at once as fit
  remote:
    # CPU cores per job
    num_cpus: 1
    # GPUs per job (a fraction shares a GPU, e.g. 0.5 runs two jobs on one)
    num_gpus: 0
