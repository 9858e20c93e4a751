# The paper's Point-Maze comparison at a size this project's 2-core CPU runs: iso-line MAP-Elites with the five
# descriptor methods and the occupancy descriptor's other two squash settings, 10 seeds each, and Brax's PPO on
# the same transition budget for 3 seeds.
#
# Sizing: a 60-generation calibration of the same presets (10 seeds side by side, 2026-12-14) measured, in
# seconds per generation of the 10 seeds: occupancy 0.48, custom 0.32, snapshots 0.29, aurora 0.61, random 0.29,
# which put the QD grid at about 85 minutes for 1800 generations. That calibration shared the cores with the
# test suite: the study itself, at commit b05e1f4, ran its 70 QD runs in 44 minutes (occupancy 15 minutes,
# mostly beside the test suite; the other groups 3 to 8 minutes each), so about 3600 generations would fill
# the 90 minutes the plan aimed at. PPO measured 1.4 s per generation's worth of transitions
# (benchmarks/ppo_budget.py at 100 generations), so each PPO seed takes about 42 minutes and 3 seeds about
# 2 hours. Measured: seed 0 took 47 minutes; seeds 1 and 2, side by side (--shard 0/2 and --shard 1/2 started
# together), 71 minutes for the two, about 1.3 times one process's throughput. The budget stays at 1800
# generations although the QD part alone would fit 3600 in 90 minutes: PPO trains on the QD runs' transition
# budget, and its 3 seeds, the fewest the plan allows, already take about 2 hours at 1800 against the 30
# minutes planned, so 3600 would make that about 4 hours. The study resumes where it stopped (QD runs from
# their checkpoints; an unfinished PPO run starts over). Results: docs/results/pointmaze-cpu and
# docs/reproducing.md.
#
# pga-occupancy and pga-custom (issue 39): PGA-MAP-Elites at QDax's iso-line sizes (the pointmaze-pga-*
# presets, 1000 generations), 3 seeds each, the baseline of pointmaze-authors' PGA-ME groups. Run them as
# that study's: `--method pga-occupancy --method pga-custom --parallel-seeds 1` in two shards side by side.
# Each finished run's record goes to docs/results/pointmaze-cpu/records. Measured (commit 204d7f3, nothing
# else running, two at a time): pga-occupancy 23, 23, 19 minutes (seeds 0, 1, 2), pga-custom 19, 20, 20.
# The seven QD groups were run again for their records (2026-12-24, commit 94ee7cf, alone, `--method` for
# each but ppo): 1.4 to 2.6 minutes of running per group, 14 minutes for the 70 runs. PPO's 3 seeds have
# no records yet (about 2.4 hours here), so docs/results/pointmaze-cpu's report, which has them, is still
# the one made from the lost run directories.
name: pointmaze-cpu
output_dir: runs/studies/pointmaze-cpu
records: docs/results/pointmaze-cpu/records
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
  - {name: pga-occupancy, config: pointmaze-pga-occupancy, seeds: 0-2}
  - {name: pga-custom, config: pointmaze-pga-custom, seeds: 0-2}
