site_name: cfframe
site_description: Relativistic Lagrangian hydrodynamics in conformally flat gravity
repo_url: ""
docs_dir: docs
theme:
  name: material
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: [docs]
      check_paths: true
exclude_docs: |
  examples/
  scripts/
  snippets/
nav:
  - Home: index.md
  - Architecture: architecture.md
  - Conventions: conventions.md
  - Command line: cli.md
  - Scenes: scenes.md
  - Output files: output.md
  - Failure modes: failure-modes.md
  - Writing plugins: writing-plugins.md
  - Benchmarks: benchmarks.md
  - Surveys on Dask (cfframe sweep): sweep.md
  - Physics:
      - CF algebra: cf-physics.md
      - OV stars and radial modes: tov.md
      - Dust collapse (exact solution): dust-exact.md
  - Hydrodynamics:
      - SPH: sph.md
      - Lattice initial data: lattice.md
  - Field solvers:
      - Spectral (reference): spectral.md
      - The CF iteration: cf-iteration.md
      - Multigrid (cross-check): multigrid.md
      - Finite elements (cross-check): fem.md
      - Comparison and failure envelopes: compare.md
      - Binary field solves: binary-field-solves.md
  - Initial data:
      - Quasi-equilibrium sequences: quasi-equilibrium.md
  - Paper runs:
      - OV stars (OV1-OV3): ov-tests.md
      - Dust collapse (DC5, DC10, DC50): dust-collapse.md
      - Binaries (QC1-QC3, RR1, RR2): binary-runs.md
  - Gravitational waves: gw.md
  - Changelog: changelog.md
