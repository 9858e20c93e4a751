# The paper's full grid: 4 tasks x 6 methods x 10 seeds at the paper's scale (PGA-MAP-Elites, 1000 generations
# of 128; PPO on the same transition budget, and on ant-maze-nojump). It is for accelerators. On this project's
# 2-core CPU, one generation of the occupancy preset measured 49.7 s (walker2d), 55.0 s (ant-trap) and 176.2 s
# (ant-maze) (docs/tasks.md) and about 1.8 s on Point-Maze (docs/benchmarks.md): one seed of one method over
# the four tasks is about 79 hours, 10 seeds of the five QD methods about 164 days. Split it over machines with
# `qdframe study studies/paper.yaml --shard i/n` and merge the output directories.
name: paper
output_dir: runs/studies/paper
seeds: 0-9
methods:
  - name: occupancy
    configs: {point-maze: pointmaze-pga-occupancy, walker2d: walker2d-occupancy, ant-trap: ant-trap-occupancy, ant-maze: ant-maze-occupancy}
  - name: custom
    configs: {point-maze: pointmaze-pga-custom, walker2d: walker2d-custom, ant-trap: ant-trap-custom, ant-maze: ant-maze-custom}
  - name: snapshots
    configs: {point-maze: pointmaze-pga-snapshots, walker2d: walker2d-snapshots, ant-trap: ant-trap-snapshots, ant-maze: ant-maze-snapshots}
  - name: aurora
    configs: {point-maze: pointmaze-pga-aurora, walker2d: walker2d-aurora, ant-trap: ant-trap-aurora, ant-maze: ant-maze-aurora}
  - name: random
    configs: {point-maze: pointmaze-pga-random, walker2d: walker2d-random, ant-trap: ant-trap-random, ant-maze: ant-maze-random}
  - name: ppo
    configs: {point-maze: pointmaze-ppo, walker2d: walker2d-ppo, ant-trap: ant-trap-ppo, ant-maze: ant-maze-ppo, ant-maze-nojump: ant-maze-nojump-ppo}
