# The documentation site: `mkdocs build --strict` (CI runs it; every warning fails it).
# Install with `pip install -e ".[docs]"`; `mkdocs serve` previews it on 127.0.0.1:8000.
site_name: fleetlight
site_description: Virtual traffic lights for robot fleets
# Where the project is published: one place to change, with [project.urls] in pyproject.toml
site_url: https://fleetlight.github.io/fleetlight/
repo_url: https://github.com/fleetlight/fleetlight
repo_name: fleetlight
edit_uri: edit/main/docs/
copyright: fleetlight developers, Apache License 2.0

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      toggle: { icon: material/brightness-7, name: Dark mode }
    - scheme: slate
      toggle: { icon: material/brightness-4, name: Light mode }

# Anything that is not a page or a file a page links to stays out of the site
exclude_docs: |
  *.py

# Every kind of broken link is a warning, so --strict fails on it
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  # CONTRIBUTING.md and CHANGELOG.md are pages too, included from the repository's root
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            extensions:
              - docs/griffe_rst.py

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - Conflicts and zones: concepts/conflicts-and-zones.md
      - The two policies: concepts/policies.md
      - The safety invariant: concepts/safety.md
  - Guides:
      - The coordinator from Python: guides/python.md
      - Nav2 / ROS 2: guides/ros2.md
      - VDA 5050: guides/vda5050.md
      - Duckietown camera: guides/duckietown.md
      - The simulator: guides/simulator.md
      - The study: guides/study.md
      - Warehouses and maps: guides/warehouses.md
  - Operations:
      - Running serve: operations/serve.md
      - Metrics, health, systemd: operations/metrics.md
      - Live view: operations/live-view.md
      - Recordings: operations/recordings.md
  - Results:
      - results/index.md
      - The paper's protocol: results/paper-protocol.md
      - Its report: results/paper-protocol/report.md
      - Safety sweep: results/safety.md
      - Steady signals, paper world report: results/signals/steady/report.md
      - Warehouse study: results/warehouse.md
      - Warehouse report: results/warehouse/report.md
      - Cross-dock report: results/crossdock/report.md
      - Duckietown: results/duckietown.md
      - Traffic-flow guidance: results/flow.md
      - Guidance, warehouse report: results/flow/warehouse/report.md
      - Guidance, warehouse 600 s report: results/flow/warehouse-600/report.md
      - Guidance, warehouse 200 robots 600 s report: results/flow/warehouse-200-600/report.md
      - Guidance, cross-dock 600 s report: results/flow/crossdock-600/report.md
      - Guidance, cross-dock 600 s with a crossing price: results/flow/crossdock-600-crossing/report.md
      - Guidance, paper world 1-10 report: results/flow/paper-50/report.md
      - Guidance, paper world report: results/flow/paper/report.md
      - ROS 2 split trials: results/ros2-split.md
  - Performance:
      - performance.md
      - The record: performance-history.md
  - API reference:
      - reference/index.md
      - The coordinator: reference/coordinator.md
      - Reports, signals and zones: reference/types.md
      - Policies: reference/policies.md
      - Conformance checks: reference/testing.md
      - The simulator: reference/sim.md
      - Experiments: reference/experiments.md
      - The camera: reference/camera.md
  - Architecture: architecture.md
  - Contributing: contributing.md
  - Changelog: changelog.md
