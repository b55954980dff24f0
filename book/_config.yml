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

repository:
  # Set this to the repository that hosts your copy: the launch buttons open it.
  url: https://github.com/sfdqn/sfdqn
  branch: main

launch_buttons:
  notebook_interface: classic
  binderhub_url: "https://mybinder.org"
  colab_url: "https://colab.research.google.com"

html:
  use_repository_button: true
  use_issues_button: false
  home_page_in_navbar: true

sphinx:
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
    - sphinx.ext.viewcode
  config:
    bibtex_reference_style: author_year
    autodoc_member_order: bysource
    autodoc_typehints: description
    napoleon_google_docstring: true
    napoleon_numpy_docstring: false
    napoleon_use_ivar: true
    nb_merge_streams: true
    nb_execution_raise_on_error: true
    suppress_warnings:
      - "mystnb.unknown_mime_type"
