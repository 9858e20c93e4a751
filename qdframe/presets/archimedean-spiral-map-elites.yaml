# MAP-Elites on the QD suite's Archimedean spiral, QDax's archimedean_spiral_v0_angle_euclidean:
# the angle in [0, 40 pi] as the genotype, the spiral's point (x, y) on a 100 x 100 grid (QDax's
# QD-suite grid), fitness always 1 (the QD score counts the filled cells). Every solution starts at
# one point, as in QDax (its start is the angle 22 pi, here the box's centre, 20 pi). The iso-line
# sigmas are QDax's iso-line defaults (0.005, 0.05 on a unit box) scaled to the angle's range; QDax's
# QD-suite test runs 0.05 and 0.1 unscaled. The other pairings: --set env.parameterization=arc-length,
# and for the arc length as the measure --set env.measures=geodesic --set 'archive.cells=[100]'.
env: {name: archimedean-spiral, parameterization: angle, measures: euclidean}
policy: {name: vector, init: centre}
scorer: {name: function}
descriptor: {name: measures}
archive: {name: grid, cells: [100, 100]}
emitter: {name: iso-line, iso_sigma: 0.628, line_sigma: 0.05}
batch_size: 128
generations: 1000
log_every: 100
