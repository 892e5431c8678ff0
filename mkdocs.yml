# The documentation site: `make docs` builds it (mkdocs build --strict) into site/, and
# tests/test_docs.py builds it in `make test`, so that a broken link, heading or API reference
# fails. `.venv/bin/python -m mkdocs serve` serves it while you edit.
site_name: magcap
site_description: >-
  Simulator and browser teleoperation console for 5-DOF magnetic capsule control with one
  permanent magnet on a 6-DOF arm
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  _griffe/

nav:
  - Getting started: index.md
  - Operator's guide: operator.md
  - Physics and controller: physics.md
  - Stomach, camera and exam: stomach.md
  - Experiments and analysis: experiments.md
  - Training: training.md
  - Backend: backend.md
  - Wire protocol: protocol.md
  - Deployment: deployment.md
  - Recording: recording.md
  - Performance: performance.md
  - Contributing: contributing.md
  - API reference:
      - sim: reference/sim.md
      - server and app: reference/processes.md

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    - scheme: default
      primary: deep orange

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - autorefs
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
            show_symbol_type_heading: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
            extensions:
              - docs/_griffe/sphinx_roles.py:SphinxRoles
