# The documentation site: `python -m mkdocs build` (into out/site) or `python -m mkdocs serve`,
# from the repository's root, with `pip install -e '.[docs]'`. tests/unit/test_site.py builds it
# with --strict: a broken link, anchor, reference or nav entry fails the tests.
site_name: etc-cosim
site_description: >-
  The event-triggered, fixed-time manipulator controller of Pan et al. (Symmetry 2024) run as a
  networked system of processes over Eclipse Zenoh
docs_dir: docs
site_dir: out/site
exclude_docs: |
  hooks.py
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

hooks:
  - docs/hooks.py            # the --help of every command, the README as home page, the API tree

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:              # paths: set by docs/hooks.py (the package as installed)
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            docstring_style: numpy
            merge_init_into_class: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Using it:
      - Running it: usage.md
      - Watching a run: watching.md
      - Performance: performance.md
  - The paper:
      - The paper, reproduced: paper.md
      - The equations: equations.md
  - Studies:
      - Triggers, laws, ablations: compare.md
      - The dynamic trigger: dynamic.md
      - Impairments and faults: faults.md
      - Sweeps and Monte Carlo: studies.md
      - Any arm: robots.md
      - "A real arm: limits and noise": real-arm.md
  - The system:
      - Design: design.md
      - Shared networks: network.md
      - Capacity: capacity.md
      - Choices: choices.md
      - Realtime: realtime.md
      - Security: security.md
      - Several hosts and the wire: deployment.md
      - Containers: containers.md
      - A real bottleneck: bottleneck.md
  - Extending it:
      - Plugins: plugins.md
      - Python API: api.md
      - Testing: testing.md
  - Commands:
      - commands/index.md
      - run: commands/run.md
      - router: commands/router.md
      - router-config: commands/router-config.md
      - certs: commands/certs.md
      - sweep: commands/sweep.md
      - montecarlo: commands/montecarlo.md
      - compare: commands/compare.md
      - capacity: commands/capacity.md
      - front: commands/front.md
      - baselines: commands/baselines.md
      - bounds: commands/bounds.md
      - plot: commands/plot.md
      - probe: commands/probe.md
      - wire-report: commands/wire-report.md
      - plugins: commands/plugins.md
      - The roles: commands/roles.md
