# The documentation site: `mkdocs serve` (live preview) or `mkdocs build --strict`
# (what `make test` runs). Pages are the Markdown files under docs/; the API reference
# (docs/api.md) is rendered from the docstrings by mkdocstrings.
site_name: marl-uav
site_description: >-
  Multi-agent RL for UAV-assisted, AoI-sensitive IoT data forwarding with distributed
  beamforming (PettingZoo + TorchRL + Hydra).
docs_dir: docs
# Raw run folders (config, metrics, logs of every run) and the policy exports are data for
# the tooling (marl_uav.results.plots, the tests), not pages: the site leaves them out.
exclude_docs: |
  results/**/runs/
  results/ppo_tuning/*/
  results/learning_check/seed*/
  results/policies/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Guide:
      - Training and evaluation: guide.md
      - Scenarios and the environment: scenarios.md
      - Adding an algorithm: adding_an_algorithm.md
      - Policies for any sensor field: generalisation.md
      - Sizing the fleet: sizing.md
      - Distilling the planner (DAgger): distillation.md
      - On-policy at scale (MAPPO, IPPO): onpolicy.md
  - Model:
      - System model: MODEL.md
      - Modelling decisions: decisions.md
      - Architecture: architecture.md
  - Evidence:
      - Leaderboard: results/leaderboard.md
      - Results: results.md
      - "The paper's claims, checked": results/standard/claims.md
      - Learning check and tuning journal: tuning.md
      - Benchmarks: benchmarks.md
  - API reference: api.md

# --strict turns every one of these warnings into a failed build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
