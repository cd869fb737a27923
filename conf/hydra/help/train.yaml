# @package hydra.help
# The page `python -m marl_uav.train --help` prints. marl_uav.console.cli renders it without
# composing the config (so without importing torch); Hydra's own --help renders the same
# page. Hence no $VARIABLES of Hydra's (write $$ for a dollar); ${marl_uav_options:GROUP}
# lists a group's options. tests/test_cli.py checks the defaults shown against the config.
app_name: marl_uav.train
header: marl_uav.train trains a policy, or scores a heuristic, on the UAV data-forwarding task
footer: "Every option and the files a run writes: docs/guide.md"
template: |-
  usage: python -m marl_uav.train [group=option ...] [key=value ...] [-m] [--cfg job]

  Trains one algorithm on one scenario (the paper's SAC-TLA on 'paper' by default) and
  writes metrics.csv, evaluation.json, checkpoints/last.pt and config.yaml into its run
  directory, outputs/<date>/<time>_<algorithm>_<scenario>/.

  Groups (group=option):
    algorithm    ${marl_uav_options:algorithm}
                 default sac_tla; random, static, greedy and mppi only evaluate
    scenario     ${marl_uav_options:scenario}
                 default paper (60 SNs, 4 UAVs, 400 m x 400 m)
    model        ${marl_uav_options:model}
                 default: the algorithm's own (sac_tla: tla)
    budget       ${marl_uav_options:budget}
                 default none: the trainer's values below
    experiment   ${marl_uav_options:experiment}
                 sweep grids, run with -m
    logger       ${marl_uav_options:logger}
                 default csv, beside metrics.csv

  Common keys (key=value, with their defaults):
    seed=0                          seed of torch, numpy and the environments
    device=auto                     auto (CUDA when present), cpu or cuda:N
    trainer.total_frames=200000     env frames to train on (all environments together)
    trainer.max_wall_seconds=null   stop, with a checkpoint, after this many seconds
    trainer.eval_every_frames=20000 a deterministic evaluation and a metrics.csv row
    trainer.progress=true           progress bars (off when stderr is not a terminal)
    trainer.num_threads=null        torch intra-op threads (null: all cores)
    env.num_envs=16                 environments stepped together
    scenario.n_sn=60                sensor nodes
    scenario.n_uav=4                UAVs (agents)
    model.window=8                  SAC-TLA's temporal window (1: ablation)
    model.obs_encoder=flat          set: read SNs and UAVs as sets (any field size)
    resume=false                    true: continue the run in hydra.run.dir
    checkpoint=null                 start from a checkpoint (.pt or run directory)
    plugins=[]                      modules that register outside algorithms (plugins=[my_pkg])

  Examples:
    python -m marl_uav.train scenario=small trainer.total_frames=50000 seed=3
    python -m marl_uav.train algorithm=greedy
    python -m marl_uav.train resume=true hydra.run.dir=outputs/<date>/<time>_sac_tla_paper
    python -m marl_uav.train -m seed=0,1,2 algorithm=sac_tla,sac

  Flags: --cfg job prints the composed config (with the overrides given) instead of
  training; -m runs a sweep; --hydra-help lists Hydra's own flags and groups.
  Every option and the files a run writes: docs/guide.md
