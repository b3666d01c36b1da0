site_name: casadi-manip
site_description: Model, analyse, control and deploy mobile manipulators with CasADi
docs_dir: docs
strict: true
# Every problem of a page is a warning, so that --strict fails on it: a page left out of the nav,
# a link to a page or an anchor that does not exist, an absolute link.
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
nav:
  - Getting started: index.md
  - The model: model.md
  - Conventions: conventions.md
  - Your own robot: robots.md
  - Mobile manipulators: mobile.md
  - Identification: identification.md
  - Tutorials:
      - Library: tutorials/library.md
      - Controllability analysis: tutorials/controllability.md
      - Compiled-C deployment: tutorials/deployment.md
      - Embedding at 1 kHz: embedding.md
  - Controllers and proofs: controllers.md
  - Firing and Monte Carlo: firing.md
  - Payloads and adaptive control: payload.md
  - NMPC in real time: nmpc.md
  - Command line:
      - controllability: cli/controllability.md
      - fit-operating-point: cli/fit-operating-point.md
      - identify: cli/identify.md
      - reproduce: cli/reproduce.md
      - codegen: cli/codegen.md
      - montecarlo: cli/montecarlo.md
      - optimize: cli/optimize.md
  - Reliability: reliability.md
  - Benchmarks: benchmarks.md
  - Paper errata: paper-errata.md
  - Equations to code: equations.md
  - API: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
markdown_extensions:
  - tables
  - toc:
      permalink: true
