# The documentation site: `mkdocs build --strict` (pip install -e ".[docs]"). It builds offline: no
# plugin that fetches, no remote fonts, no social cards.
site_name: ovruf
site_description: The reference implementation of OV-RUF, a navigation method for robot soccer, in MuJoCo
docs_dir: docs
theme:
  name: material
  font: false
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.highlight
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Viewer: viewer.md
  - Report: report.md
  - Methods: methods.md
  - Protocol: protocol.md
  - Perception: perception.md
  - Robots: robots.md
  - Plugins: plugins.md
  - Python API: api.md
  - Learning: envs.md
  - Learning at scale: learning.md
  - Teams (PettingZoo): team_envs.md
  - Cluster: cluster.md
  - Performance: performance.md
  - Files: files.md
  - Internals: internals.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - attr_list
  - tables
  # GitHub's heading ids, so that a link works on the site and on GitHub alike
  - toc:
      permalink: true
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            # the types are in the docstrings' words and in the signatures where they help, and
            # parameters that share a meaning share an entry ("trials, seed: ..."): griffe's wish for
            # an annotation on each, and an entry of one name each, is not a broken page
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
