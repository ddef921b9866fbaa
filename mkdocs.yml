site_name: ehservo
site_description: Position control of electrohydraulic servo-actuators with the fewest sensors
site_dir: site
docs_dir: docs
strict: true
exclude_docs: |
  *.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Reproduce the paper: tutorials/reproduce-the-paper.md
      - Differentiate a log: tutorials/differentiate-a-log.md
      - Closed loop: tutorials/closed-loop.md
      - Sweeps: tutorials/sweeps.md
      - Export to C: tutorials/export-c.md
      - Export an FMU: tutorials/export-fmu.md
      - Bring your own bench: tutorials/bring-your-own-bench.md
  - On a microcontroller: microcontroller.md
  - The paper, corrected: paper-corrected.md
  - Single-rod cylinders: single-rod.md
  - Derivations of the laws: derivations.md
  - Adaptive robust control: adaptive-robust.md
  - API reference:
      - differentiators: api/differentiators.md
      - plant: api/plant.md
      - control: api/control.md
      - simulation: api/simulation.md
      - trajectories: api/trajectories.md
      - io: api/io.md
      - experiments: api/experiments.md
      - analysis: api/analysis.md
      - export: api/export.md
      - sweep: api/sweep.md
      - identify: api/identify.md

markdown_extensions:
  - admonition
  - toc:
      permalink: true
  - tables
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            show_if_no_docstring: true
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
            filters: ["!^_"]
            extensions:
              - docs/griffe_rst.py:RstToMarkdown
              - docs/griffe_rst.py:FieldMetadata
