# PGA-MAP-Elites on Ant-Maze with 10 snapshots of the state ("CVT-ME, Snapshots"), at the paper's scale.
env: {name: ant-maze}
policy: {name: mlp, hidden: [256, 256], init: lecun-uniform}
descriptor: {name: snapshots, n: 10}
archive: {name: cvt, centroids: 1001, generator: kmeans, samples: 50000}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [256, 256]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 128
generations: 1000
log_every: 5
