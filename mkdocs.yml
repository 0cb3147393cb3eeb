site_name: binscal-jax
site_description: Strapdown INS in JAX and gyro-bias calibration by control angular rates
docs_dir: docs
site_dir: site
strict: true
validation:
  links:
    anchors: warn  # a link to a missing heading fails the strict build too

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

# The hooks add the committed figures/ and generate the command-line reference from the
# parsers themselves (docs/_hooks/hooks.py); the griffe extension lets the docstrings' list
# style render (docs/_hooks/griffe_lists.py). Neither is a page.
hooks:
  - docs/_hooks/hooks.py
exclude_docs: |
  _hooks/

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

extra_javascript:
  - _static/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            # The package's docstrings are Kidger style (**Arguments:**, **Returns:**) in
            # Markdown, not Google or NumPy sections: render them as Markdown.
            docstring_style: null
            extensions:
              - docs/_hooks/griffe_lists.py:KidgerLists
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: false
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - The method and its uncertainty: method.md
  - Module notes: modules.md
  - File formats and units: formats.md
  - Command line: cli.md
  - Notebooks: notebooks.md
  - Sweeps on a cluster: sweeps.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Navigation core (nav): api/nav.md
      - Error model (model): api/model.md
      - Simulation (sim): api/sim.md
      - Noise analysis (noise): api/noise.md
      - Calibration methods (calib): api/calib.md
      - Tuning and sweeps (tuning): api/tuning.md
      - Input and output (io): api/io.md
      - Figures (plots): api/plots.md
      - Errors and units: api/base.md
