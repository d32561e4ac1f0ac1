site_name: agv-cosim
site_description: FMI co-simulation of AGV trajectory-tracking control
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using it:
      - Running: running.md
      - Watching a run: animate.md
      - Tuning: tuning.md
      - Python API: api.md
      - Results: results.md
  - The system:
      - The FMUs: fmus.md
      - Model choices: choices.md
      - The model: model.md
      - Failure behaviour: failures.md
      - Trust model: trust.md
  - Integration:
      - Other FMI tools: interop.md
      - Notes for integrators: integrators.md
      - FMI facts: fmi-notes.md
      - FMI 3.0: fmi3.md
      - Extending: extending.md
  - Development:
      - Layout: layout.md
      - Performance: performance.md
      - Testing: testing.md
      - Mutation check: mutation.md
  - API reference: reference.md
validation:
  nav:
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
