# PGA-MAP-Elites on Ant-Maze with random niching ("ME, Random"), at the paper's scale.
env: {name: ant-maze}
policy: {name: mlp, hidden: [256, 256], init: lecun-uniform}
descriptor: {name: random, k: 1}
archive: {name: grid, cells: [1001]}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [256, 256]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 128
generations: 1000
log_every: 5
