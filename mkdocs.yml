site_name: piezonav
site_description: >-
  Energy-autonomous multirotor UAV research: a coupled piezoelectric FE harvesting model, an energy-aware JAX
  navigation env, DQN/PPO/SAC agents, the paper's experiment matrix and a MAVLink flight link.
docs_dir: docs
exclude_docs: |
  /_hooks/
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    scheme: default

hooks:
  - docs/_hooks/pages.py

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
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/_hooks/griffe_sphinx_markup.py:SphinxMarkup
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - The harvesting model: guides/harvest.md
      - The four-arm frame: guides/frame.md
      - Circuits and the bench rig: guides/circuits.md
      - The navigation env: guides/nav.md
      - Training and the agent presets: guides/training.md
      - Reproducing the paper: guides/reproduce.md
      - Flying over MAVLink: guides/flying.md
      - Conventions and reproducibility: guides/conventions.md
  - Reference:
      - CLI: reference/cli.md
      - API:
          - piezonav (core): reference/api/core.md
          - piezonav.harvest: reference/api/harvest.md
          - piezonav.nav: reference/api/nav.md
          - piezonav.agents: reference/api/agents.md
          - piezonav.experiments: reference/api/experiments.md
          - piezonav.deploy: reference/api/deploy.md
  - The studies behind the defaults:
      - Index: studies/index.md
      - Harvest: studies/harvest.md
      - Env: studies/env.md
      - Agents: studies/agents.md
      - Agent studies: studies/studies.md
      - Reproduce: studies/reproduce.md
      - Peers: studies/peers.md
      - Report: studies/report.md
      - Quality: studies/quality.md
      - Goldens: studies/goldens.md
  - Architecture: architecture.md
  - Changelog: changelog.md
