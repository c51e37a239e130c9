# The documentation site: `bash scripts/docs.sh` renders the gallery's videos and builds it into
# site/ with --strict (a broken link, a missing reference or a notebook that fails is an error).
site_name: gelatina
site_description: Dynamic animation of elastic solid bodies made of linear tetrahedra
repo_name: gelatina
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: deep orange
hooks:
  - scripts/docs_hooks.py
plugins:
  - search
  - mkdocs-jupyter:
      execute: true
      allow_errors: false
      include: ["notebooks/*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Tutorials:
      - Your first scene: notebooks/first_scene.ipynb
      - Your own mesh: notebooks/your_own_mesh.ipynb
      - Constraints: tutorials/constraints.md
      - Collisions: tutorials/collisions.md
      - Export to Blender, Houdini and ParaView: tutorials/export.md
      - A sweep: tutorials/sweep.md
      - A sweep in a notebook: notebooks/a_sweep.ipynb
  - Gallery: gallery.md
  - Scene files:
      - The format: scene-format.md
      - Reference: scene-file-reference.md
  - API reference: api.md
  - Recordings:
      - What a recording guarantees: reliability.md
      - The file format: recording-format.md
      - Export: export.md
  - Meshing: meshing.md
  - Physics: physics.md
  - Benchmarks: benchmarks.md
  - Architecture: ARCHITECTURE.md
not_in_nav: |
  gallery/*
# What the sweep notebook writes when the build executes it.
exclude_docs: |
  notebooks/torus-sweep/
