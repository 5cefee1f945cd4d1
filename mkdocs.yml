site_name: dynshape
site_description: Robust hitting by dynamics shaping
repo_name: dynshape
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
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
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
nav:
  - Home: index.md
  - User guide:
      - The main job: guide/reproduce.md
      - Your own arm: guide/your-arm.md
      - Joint friction and armature: guide/friction.md
      - Model error: guide/model-error.md
      - Closed loop: guide/closed-loop.md
      - Known-good tasks: arms.md
      - Prediction: guide/prediction.md
      - "Closed loop, the prediction": guide/closed-loop-prediction.md
      - Noise models: guide/noise.md
      - "Your task": guide/task.md
      - "The task at the command line, simulate": guide/simulate.md
      - The two planners: guide/planners.md
      - Studies: guide/studies.md
      - Maps: guide/maps.md
      - Export: guide/export.md
      - Animation: guide/animation.md
      - Tracing a path: guide/trace.md
      - "Errors and refusals": guide/errors.md
  - Command reference: cli.md
  - Design: design.md
  - API reference:
      - api/index.md
      - dynshape: api/dynshape.md
      - Model and shared values: api/model.md
      - dynshape.dynamics: api/dynamics.md
      - dynshape.analysis: api/analysis.md
      - dynshape.planning: api/planning.md
      - dynshape.simulation: api/simulation.md
      - dynshape.experiments: api/experiments.md
      - dynshape.report: api/report.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
