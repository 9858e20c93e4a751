# PGA-MAP-Elites on Walker 2D with random niching ("ME, Random"), at the paper's scale.
env: {name: walker2d}
policy: {name: mlp, hidden: [64, 64], init: lecun-uniform}
descriptor: {name: random, k: 1}
archive: {name: grid, cells: [1001]}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [64, 64]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 128
generations: 1000
log_every: 10
