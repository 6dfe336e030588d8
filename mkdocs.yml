# The documentation site: `pip install ".[docs]"`, then `mkdocs serve` (read it at
# http://127.0.0.1:8000) or `mkdocs build --strict` (into site/).  The worked examples are run
# while the site is built, so a broken example fails the build; the API reference is generated
# from the docstrings (docs/hooks/site.py).
site_name: bumpyline
site_description: >-
  A single ball moving down a bumpy inclined line: reference software for Dippel, Batrouni &
  Wolf, Phys. Rev. E 54, 6845 (1996).
docs_dir: docs
strict: true
exclude_docs: |
  hooks/

theme:
  name: material
  font: false               # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: blue grey
      toggle:
        icon: material/weather-night
        name: Dark mode
    - scheme: slate
      primary: blue grey
      toggle:
        icon: material/weather-sunny
        name: Light mode

hooks:
  - docs/hooks/site.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: true
              warn_missing_types: false
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            merge_init_into_class: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2

nav:
  - Getting started: index.md
  - User guide:
      - bumpyline run: guide/run.md
      - bumpyline theory: guide/theory.md
      - bumpyline sweep: guide/sweep.md
      - bumpyline export: guide/export.md
      - bumpyline phase: guide/phase.md
      - bumpyline reproduce: guide/reproduce.md
      - bumpyline figure: guide/figure.md
      - bumpyline animate: guide/animate.md
      - bumpyline dynamics: guide/dynamics.md
  - A tour in Python: tour.md
  - The model: model.md
  - The hybrid integrator: hybrid.md
  - The event-driven integrator: event.md
  - "The 3D model: a sphere on a rough plane": plane.md
  - The return map: dynamics.md
  - Sweeps and clusters: sweeps.md
  - Reproducing the paper: figures.md
  - LAMMPS cross-check: lammps.md
  - "Architecture: the floors of the package": architecture.md
  # "API reference" is appended by docs/hooks/site.py: one page per public module.
