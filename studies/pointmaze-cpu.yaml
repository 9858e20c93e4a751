# The paper's Point-Maze comparison at a size this project's 2-core CPU runs: iso-line MAP-Elites with the five
# descriptor methods and the occupancy descriptor's other two squash settings, 10 seeds each, and Brax's PPO on
# the same transition budget for 3 seeds.
#
# Sizing, measured with a 60-generation calibration of the same presets (10 seeds side by side, 2 cores,
# 2026-12-14): seconds per generation of the 10 seeds, after compiling: occupancy 0.48, custom 0.32, snapshots
# 0.29, aurora 0.61 (two trainings in the window; they are 19 in 1800 generations), random 0.29. With the two
# squash variants (occupancy's cost) that is about 2.7 s per generation of the whole QD grid, so 1800
# generations take about 85 minutes plus compiling (about 3 minutes). PPO measured 1.4 s per generation's
# worth of transitions (benchmarks/ppo_budget.py at 100 generations), so each PPO seed takes about 42 minutes:
# 30 minutes hold none, and the issue's minimum of 3 seeds takes about 2 hours. The study resumes where it
# stopped (QD runs from their checkpoints; an unfinished PPO run starts over).
name: pointmaze-cpu
output_dir: runs/studies/pointmaze-cpu
seeds: 0-9
methods:
  - {name: occupancy, config: pointmaze-occupancy, set: {generations: 1800}}
  - {name: occupancy-squash-all, config: pointmaze-occupancy, set: {generations: 1800, descriptor.squash: all}}
  - {name: occupancy-squash-none, config: pointmaze-occupancy, set: {generations: 1800, descriptor.squash: none}}
  - {name: custom, config: pointmaze-custom, set: {generations: 1800}}
  - {name: snapshots, config: pointmaze-snapshots, set: {generations: 1800}}
  - {name: aurora, config: pointmaze-aurora, set: {generations: 1800}}
  - {name: random, config: pointmaze-random, set: {generations: 1800}}
  - {name: ppo, config: pointmaze-ppo, set: {generations: 1800}, seeds: 0-2}
