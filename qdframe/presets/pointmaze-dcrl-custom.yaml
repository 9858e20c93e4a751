# DCRL-MAP-Elites with the custom descriptor, the final (x, y): pointmaze-pga-custom's task, policy,
# archive, batch and GA half, with QDax 0.5.0's DCRL-ME emitter (a quarter of the batch policy gradient
# on a descriptor-conditioned critic, a quarter actor injection). The critic is pointmaze-pga-custom's
# 64x64 (as in QDax's own DCRL-ME example); the rewards it learns are shifted by QDax's Point-Maze
# offset, 2.3431, and clipped at 0 (the archive keeps the task's fitness).
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64], init: lecun-uniform}
descriptor: {name: last-position}
archive: {name: cvt, centroids: 1001, generator: kmeans, samples: 50000}
emitter:
  name: dcrl-me
  proportion_pg: 0.25
  proportion_ai: 0.25
  td3: {critic_hidden: [64, 64]}
  reward_offset: 2.3431
  iso_line: {iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 1000
log_every: 20
