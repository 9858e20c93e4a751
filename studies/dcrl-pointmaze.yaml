# DCRL-ME against PGA-ME on Point-Maze at the authors' settings (issue 29): the custom descriptor
# (final position), the iso-line half at iso 0.05 / line 0.1, a fresh random start per evaluation,
# batch 128, TD3 critics of 3000 steps a generation. Seeds 0-2, fixed before the runs.
# Smoke size: 100 generations of the presets' 2000 (a PGA-ME generation takes seconds on this 2-core
# CPU, so the full length is accelerator work). Results: docs/results/dcrl-pointmaze.
name: dcrl-pointmaze
output_dir: runs/studies/dcrl-pointmaze
seeds: 0-2
methods:
  - {name: dcrl-me, config: pointmaze-authors-dcrl-custom, set: {generations: 100, log_every: 10}}
  - {name: pga-me, config: pointmaze-authors-pga-custom, set: {generations: 100, log_every: 10}}
