# @package hydra.help
# The page `python -m marl_uav.evaluate --help` prints (marl_uav.console.cli; Hydra's own --help
# renders the same). No $VARIABLES of Hydra's (write $$ for a dollar);
# ${marl_uav_options:GROUP} lists a group's options. tests/test_cli.py checks the defaults.
app_name: marl_uav.evaluate
header: marl_uav.evaluate scores a trained policy or a heuristic on deterministic episodes
footer: "Every option and the files an evaluation writes: docs/guide.md"
template: |-
  usage: python -m marl_uav.evaluate (policy=NAME | checkpoint=PATH | algorithm=NAME) [key=value ...]

  Runs the episodes side by side and writes evaluation.json (time_avg_aoi, energy_kj,
  q_fraction, coverage, per-agent returns) and episode.gif into its run directory,
  outputs/eval/<date>/<time>_<name>/.

  What to evaluate (one of):
    policy=NAME        a shipped policy export: docs/results/policies/NAME.pt
                       (sac_tla_paper, ppo_paper, ...), or a path to one
    checkpoint=PATH    a run of marl_uav.train (its checkpoints/last.pt or the directory)
    algorithm=NAME     a heuristic or the planner: random, static, greedy, mppi
                       (all options: ${marl_uav_options:algorithm})
    scenario=NAME      for a heuristic: ${marl_uav_options:scenario} (default paper);
                       a policy brings its own, scenario.KEY=VALUE changes it
                       (scenario.n_uav, scenario.n_sn: a size-free policy only, zero-shot)

  Common keys (key=value, with their defaults):
    episodes=10        episodes, each from its own start
    seed=0             seed of the starts (and of the random heuristic)
    gif=true           write episode.gif (false: skip it, the slow part on a CPU)
    gif_steps=null     slots in the GIF (null: the whole episode)
    device=auto        auto (CUDA when present), cpu or cuda:N
    progress=true      progress bars (off when stderr is not a terminal)
    plugins=[]         modules that register outside algorithms (a run's own: plugins=[MODULE])

  Examples:
    python -m marl_uav.evaluate policy=sac_tla_paper gif=false
    python -m marl_uav.evaluate checkpoint=outputs/<run>/checkpoints/last.pt episodes=20
    python -m marl_uav.evaluate algorithm=greedy scenario=small scenario.n_sn=30
    python -m marl_uav.evaluate policy=dagger_set_layouts scenario.n_uav=6 scenario.n_sn=100

  Flags: --cfg job prints the composed config instead of evaluating; --hydra-help lists
  Hydra's own flags. Every option: docs/guide.md
