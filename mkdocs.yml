site_name: usv_envs
site_description: Formation control of underactuated surface vessels as PettingZoo and Gymnasium environments
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Environments: environment.md
  - Model: model.md
  - Reproduction: reproduction.md
  - Training:
      - SB3 and evaluation: training.md
      - RLlib: rllib.md
      - TorchRL and BenchMARL: torchrl.md
      - rl-zoo3: rl-zoo3.md
  - Performance: performance.md
  - Architecture: architecture.md
  - Failure modes: failure-modes.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
