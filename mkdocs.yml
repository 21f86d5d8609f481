# The documentation site: `mkdocs build --strict` (CI) or `mkdocs serve`. Pages are the files of docs/;
# the home page is README.md itself (mkdocs_hooks.py), so nothing is written twice.
site_name: dreps-gym
site_description: Dual REPS (DREPS) episodic policy search with Gymnasium robotics tasks and an SB3-style trainer
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - mkdocs_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
not_in_nav: |
  /results/**
nav:
  - Home: index.md
  - Theory: theory.md
  - The improved DREPS: algorithm.md
  - Guarantees: guarantees.md
  - Environments: environments.md
  - Any Gymnasium env: gymnasium.md
  - The trainer: trainer.md
  - Command line: cli.md
  - Tuning: tuning.md
  - TensorBoard tags: tensorboard.md
  - Benchmarks: benchmarks.md
  - Results: results.md
  - Architecture: architecture.md
  - API reference:
      - The numerical core: api/core.md
      - Strategies: api/strategies.md
      - The trainer: api/trainer.md
      - Environments: api/envs.md
