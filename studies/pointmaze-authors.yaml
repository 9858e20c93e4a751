# Point-Maze as the paper's authors ran it (issue 25): the pointmaze-authors-* presets, i.e. the paper's
# stated sizes (batch 128, 501 bins, 1001 centroids, table 4) and, where the text is silent, their public
# notebook's values (QDax pull request #240): iso-line at iso 0.05 / line 0.1 where pointmaze-cpu uses
# QDax's defaults 0.005 / 0.05, QDax's LeCun-uniform policy draw, a random start per evaluation, 2000
# generations. Beside them, to take the changes apart:
# - occupancy-fixed-starts, custom-fixed-starts: the same with one fixed start (qdframe's default);
# - occupancy-sizes-only, custom-sizes-only: pointmaze-cpu's runs (equinox's draw, fixed start, 1800
#   generations) with only the iso-line sizes changed, so each differs from its pointmaze-cpu method in
#   those two numbers alone;
# - pga-occupancy, pga-custom: PGA-MAP-Elites at the authors' settings, 3 seeds of 1000 generations.
#   Measured (issue 39, commit bd60ae8, nothing else running): two processes side by side, a seed each
#   (`--method pga-occupancy --method pga-custom --parallel-seeds 1 --shard 0/2` and `--shard 1/2`),
#   finish 6.6 seeds an hour against 4.4 for one run alone and 6.3 for two seeds as one program
#   (benchmarks/study_schedule.py, 20 generations). The six runs, in three rounds of two, took, in minutes
#   per run: pga-occupancy 24, 24, 20 (seeds 0, 1, 2), pga-custom 20, 24, 24, i.e. 1.18 to 1.42 s per
#   generation with nothing else running (the spread is the machine's own), 68 minutes in all.
# The GA groups (2026-12-24, commits 65e7325 to 94ee7cf, alone, 10 seeds of a group as one program) took
# 1.5 to 2.5 minutes of running per group, 18 minutes for the 90 runs.
# Run in two shards side by side (--shard 0/2 and --shard 1/2); a killed shard resumes from its
# checkpoints, and every finished run's record is in docs/results/pointmaze-authors/records, so a fresh
# clone runs only what has no record. Results: docs/results/pointmaze-authors and docs/reproducing.md.
name: pointmaze-authors
output_dir: runs/studies/pointmaze-authors
records: docs/results/pointmaze-authors/records
seeds: 0-9
methods:
  - {name: occupancy, config: pointmaze-authors-occupancy}
  - {name: occupancy-fixed-starts, config: pointmaze-authors-occupancy, set: {scorer.random_starts: false}}
  - {name: custom, config: pointmaze-authors-custom}
  - {name: custom-fixed-starts, config: pointmaze-authors-custom, set: {scorer.random_starts: false}}
  - {name: snapshots, config: pointmaze-authors-snapshots}
  - {name: aurora, config: pointmaze-authors-aurora}
  - {name: random, config: pointmaze-authors-random}
  - name: occupancy-sizes-only
    config: pointmaze-occupancy
    set: {generations: 1800, emitter.iso_sigma: 0.05, emitter.line_sigma: 0.1}
  - name: custom-sizes-only
    config: pointmaze-custom
    set: {generations: 1800, emitter.iso_sigma: 0.05, emitter.line_sigma: 0.1}
  - {name: pga-occupancy, config: pointmaze-authors-pga-occupancy, set: {generations: 1000}, seeds: 0-2}
  - {name: pga-custom, config: pointmaze-authors-pga-custom, set: {generations: 1000}, seeds: 0-2}
