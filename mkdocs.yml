site_name: grancd
site_description: Soft granular materials by finite elements and nonsmooth contact dynamics
docs_dir: docs
exclude_docs: |
  hooks/
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks/config_reference.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
nav:
  - Home: index.md
  - Method: method.md
  - Verification: verification.md
  - Configuration: configuration.md
  - Tutorials:
      - One disk between plates: tutorials/single-disk.md
      - A compaction: tutorials/compaction.md
      - A parameter sweep: tutorials/sweep.md
      - Reading results: tutorials/results.md
      - Frames in ParaView: tutorials/paraview.md
  - API reference: api.md
