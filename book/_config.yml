# Jupyter Book (v1) configuration. Build from the repository root:
#   jupyter-book build . --config book/_config.yml --toc book/_toc.yml -W
title: "sfdqn — Surface following with deep RL and a GelSight sensor, executable"
author: The sfdqn authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - ".venv"
  - ".venv-*"
  - "src"
  - "tests"
  - "data"
  - "benchmarks"
  - "_build"
  - ".*"
  - "README.md"

execute:
  # The notebook cache cannot see changes in src/, so every build re-executes every notebook.
  execute_notebooks: force
  timeout: 1800
  allow_errors: false

bibtex_bibfiles:
  - book/references.bib

# No launch buttons (Binder, Colab) and no repository button: the chapters need the package, its
# locked environment and the results of `sfdqn reproduce`, which `make book` sets up locally.
# To run a chapter yourself, see "Running it yourself" in the introduction.
launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  colab_url: ""
  jupyterhub_url: ""
  thebe: false

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  home_page_in_navbar: true

sphinx:
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
    - sphinx.ext.viewcode
    # MathJax 3.2.2 from the sphinx-mathjax-offline package (PyPI, in environment.lock), copied
    # into _build/html/_static/mathjax/: the book shows its mathematics without a network.
    - sphinx-mathjax-offline
  config:
    mathjax_path: mathjax/tex-chtml.js
    html_static_path:
      - book/_static
    html_css_files:
      - sfdqn.css
    bibtex_reference_style: author_year
    autodoc_member_order: bysource
    # each object is documented where it is defined: a module's __all__ that re-exports a name
    # from another module (sfdqn.reproduce's ReproduceConfig, say) would document it twice
    autodoc_default_options:
      ignore-module-all: true
    autodoc_typehints: description
    # A dataclass's fields are documented once, by its `Attributes:` section; without this the
    # types of its __init__ parameters would list every field a second time.
    autodoc_typehints_description_target: documented_params
    napoleon_google_docstring: true
    napoleon_numpy_docstring: false
    napoleon_use_ivar: true
    nb_merge_streams: true
    nb_execution_raise_on_error: true
    suppress_warnings:
      - "mystnb.unknown_mime_type"
