# PGA-MAP-Elites (half TD3 policy gradient, half iso-line GA; the paper's table 4) with the occupancy descriptor.
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64], init: lecun-uniform}
descriptor: {name: occupancy, bins: 501, parts: state-action}
archive: {name: cvt, centroids: 1001, generator: dirichlet}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [64, 64]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 128
generations: 1000
log_every: 20
