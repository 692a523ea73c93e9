site_name: uvms
site_description: Underwater vehicle-manipulator systems in Python
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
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
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using uvms:
      - The run folder: run-folder.md
      - The engine: engine.md
      - Sweeps: sweeps.md
      - Vehicles: vehicles.md
      - The intervention: intervention.md
      - The rendered camera: camera.md
      - ROS 2: ros2.md
  - How-tos:
      - A new task: howto-new-task.md
      - A new vehicle: howto-new-vehicle.md
      - A new scenario: howto-new-scenario.md
  - Design:
      - The controller: controller.md
      - The vehicle model: vehicle-model.md
      - Geometry and contact: geometry.md
      - Conventions: conventions.md
      - Architecture: architecture.md
  - Results:
      - Studies: results.md
      - Benchmarks: benchmarks.md
      - Tests: tests.md
  - API reference:
      - uvms: api/uvms.md
      - uvms.model: api/model.md
      - uvms.dynamics: api/dynamics.md
      - uvms.geometry: api/geometry.md
      - uvms.actuators: api/actuators.md
      - uvms.control: api/control.md
      - uvms.vision: api/vision.md
      - uvms.analysis: api/analysis.md
      - uvms.sim: api/sim.md
      - uvms.scenarios: api/scenarios.md
      - uvms.batch: api/batch.md
      - uvms.envs: api/envs.md
      - uvms.viz: api/viz.md
      - uvms.export: api/export.md
