# The docs site: `make docs` (mkdocs build --strict, output in site/, ignored by git).
site_name: tetherperch
site_description: Design, plan, learn and check tethered perching of drones on tree branches
docs_dir: docs
site_dir: site
strict: true

# Every link, anchor and page is checked: a broken one fails `mkdocs build --strict`.
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# the script that draws fig3_geometry.png is not a page
exclude_docs: |
  make_fig3.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # The types are in the signatures, and one Args line may name several
            # parameters ("l1_m, l2_m: ..."), as the code's docstrings do.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true  # a dataclass's fields, typed, in its signature
            filters: public
            heading_level: 2

nav:
  - Home: index.md
  - Install: install.md
  - Tutorial: tutorial.md
  - Scenarios (config): config.md
  - Results: results.md
  - The model:
      - Geometry (Eq. 1, Fig. 3): geometry.md
      - The flip MDP: flip.md
      - Learning the flip: learning.md
      - The flight plan: plan.md
      - The MuJoCo twin: twin.md
      - Recordings (MCAP, ROS 2): recording.md
      - Controller and approach: control_approach.md
      - Sweeps: sweep.md
      - The reproduce report: reproduce.md
  - Trust and files: security.md
  - Assumptions: assumptions.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api.md
      - The Scenario: api-scenario.md
      - Physics: api-physics.md
      - The flip MDP: api-flip.md
      - Approach and plan: api-plan.md
      - Policies: api-learn.md
