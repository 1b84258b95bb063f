site_name: pursuit-env
site_description: Pursuit-evasion in cluttered 2-D workspaces with wave, harmonic and diffusion potential planners (PettingZoo / Gymnasium)
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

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
          paths: [.]
          options:
            docstring_style: numpy
            # Style nits in a docstring (a parameter without a type, say) are not build
            # errors; a page that does not resolve still is.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            heading_level: 2

# Links into the repository outside docs/ (tests, models, the package) are plain text
# or absolute links; a page of the nav that is missing is still an error.
validation:
  omitted_files: info
  absolute_links: info
  unrecognized_links: info
  nav:
    not_found: warn

nav:
  - Home: index.md
  - Install: install.md
  - The environment: env.md
  - Policies: policies.md
  - Maps: maps.md
  - Fields and physics: fields.md
  - Training: train.md
  - Benchmark: benchmark.md
  - The pursuit-env command: commands.md
  - Scaling out: scaling.md
  - Performance: performance.md
  - Guarantees: guarantees.md
  - The paper's reproduction: reproduction.md
  - Learned adversaries:
      - Protocol: adversaries.md
      - Results: adversaries_results.md
      - The first learned evader: training.md
      - Tuning the wave pursuer: tuning.md
      - Partial observability: partial_observability.md
  - Development: development.md
  - Citing: citing.md
  - API reference:
      - pursuit_env: api/pursuit_env.md
      - pursuit_env.fields: api/fields.md
      - pursuit_env.analysis: api/analysis.md
      - agents: api/agents.md
      - agents.envs: api/envs.md
      - agents.training: api/training.md
      - agents.benchmark: api/benchmark.md
