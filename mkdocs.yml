# The documentation site: `mkdocs build --strict` (CI: warnings are errors), `mkdocs serve`
site_name: zswarm
site_description: Distributed formation-control swarm over Eclipse Zenoh, one process per robot
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Running: running.md
  - Formations: formations.md
  - Experiments: experiments.md
  - Deployment: deployment.md
  - Troubleshooting: troubleshooting.md
  - Performance: performance.md
  - Design: design.md
  - Scenario keys: scenario-keys.md
  - API reference: api.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
