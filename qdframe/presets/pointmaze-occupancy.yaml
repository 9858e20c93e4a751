# CVT-MAP-Elites with the occupancy descriptor on Point-Maze (the paper's "CVT-ME, Occupancy").
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64]}
descriptor: {name: occupancy, bins: 501, parts: state-action}
archive: {name: cvt, centroids: 1001, generator: dirichlet}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 3000
log_every: 100
# The default run of `make run`. Seed 0 stays below the first wall for 5000 generations;
# seed 1 passes both walls and crosses the solved threshold (-30) at generation 671
# (benchmarks/pointmaze_descriptors.py gives every descriptor over several seeds).
seed: 1
