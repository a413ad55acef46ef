# The docs site (issue 26): `pip install -e '.[docs]' && mkdocs build --strict` (tests/test_docs_site.py builds it).
# MkDocs because the pages are already Markdown (the README's links work on the site and on a forge alike)
# and mkdocstrings reads the numpydoc docstrings statically (griffe): no import, so no compile.
site_name: auvdepth
site_description: Robust depth control of a hybrid AUV, from the paper to a tool you can run, check and put on a vehicle
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - User guide:
      - Reproduce the paper: guide/reproduce-the-paper.md
      - My vehicle: guide/my-vehicle.md
      - My reference: guide/my-reference.md
      - My shifter (design gains): guide/my-shifter.md
      - My sensors (environment): guide/my-sensors.md
      - The state estimator: guide/estimator.md
      - Straight and safe flight: guide/straight-and-safe.md
      - Waves: guide/waves.md
      - Robustness (Monte Carlo, sweeps, clusters): guide/robustness.md
      - Hardware (export): guide/hardware.md
      - FMUs and MCAP logs (Simulink, OpenModelica, FMPy, Foxglove): guide/fmu.md
      - Stability (check-gains): guide/stability.md
      - Python API: guide/python-api.md
      - Add a law (the registry): guide/registry.md
      - The optimal-control bound: guide/optimal-bound.md
      - NMPC with reference preview: guide/nmpc.md
      - Named interfaces, the C drivers' layout, lint: guide/interfaces.md
      - Reliability (hostile input, the fuzzer): guide/reliability.md
  - Commands: commands.md
  - File formats: file-formats.md
  - Results: results.md
  - Analysis: analysis.md
  - Internals: internals.md
  - The whole command around its kernel: command-speed.md
  - Derivations:
      - Lyapunov analysis: lyapunov.md
      - The rate-aware law: rate_aware_law.md
      - SIMD lanes: simd.md
  - Reference notes:
      - Prestero's coefficients: reference/remus100-prestero.md
      - Parameter names: reference/parameter-names.md
      - The paper's misprints: reference/seed-notes.md
  - Study outputs:
      - Results table (figures): figures/results.md
      - Robustness table (figures): figures/robustness.md
  - API reference: api.md
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
hooks:
  - .ci/mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [build/api-src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
