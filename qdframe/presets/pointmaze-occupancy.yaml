# CVT-MAP-Elites with the occupancy descriptor on Point-Maze, iso-line GA only: the paper's "CVT-ME,
# Occupancy" without its policy-gradient half (pointmaze-pga-occupancy is the paper's configuration).
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64]}
descriptor: {name: occupancy, bins: 501, parts: state-action}
archive: {name: cvt, centroids: 1001, generator: dirichlet}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 3000
log_every: 100
# The default run of `make run`. Run side by side, seeds 0 and 1 both crossed the solved
# threshold (-30), at generations 364 and 912 (`qdframe run pointmaze-occupancy --seeds 0-1`);
# benchmarks/pointmaze_descriptors.py gives every descriptor over several seeds.
seed: 0
