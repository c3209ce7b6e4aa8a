site_name: harv_torchrl
site_description: >-
  F/A-18 HARV spin-recovery controllers: a batched differentiable PyTorch plant, TorchRL
  environments, PPO training and a held-out benchmark
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Training: training.md
  - Evaluation: evaluation.md
  - The plant: plant.md
  - The plant's equations: MODEL.md
  - The data: DATA.md
  - Performance: performance.md
  - Experiments: experiments.md
  - API reference: api.md

markdown_extensions:
  - admonition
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
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 3
            merge_init_into_class: true
            show_signature_annotations: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# the shipped policies and bench JSON are data the pages name by path, not pages
exclude_docs: |
  policies/
