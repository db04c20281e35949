site_name: rcpo_jax
site_description: PPO under a constraint with RCPO, in pure JAX
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The algorithm: algorithm.md
  - The on-policy family: algorithms.md
  - The trust-region family: algorithms-trust-region.md
  - Python API: api.md
  - Command line: cli.md
  - Config fields: config.md
  - Environments and costs: environments.md
  - The velocity suite: velocity-suite.md
  - Your own environment: own-env.md
  - Long runs: long-runs.md
  - Results: results.md
  - Performance: performance.md
  - Development: development.md

hooks:
  - scripts/docs_hooks.py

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
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            docstring_style: google
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
