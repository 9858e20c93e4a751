# MAP-Elites on the 12-joint planar arm: the hand's (x, y) on a 100 x 100 grid, fitness minus the
# variance of the angles. The iso-line sigmas are QDax's arm values (0.005, 0.05 on genotypes in
# [0, 1]) scaled to angles in [-pi, pi].
env: {name: arm, joints: 12}
policy: {name: vector, init: uniform}
scorer: {name: function}
descriptor: {name: measures}
archive: {name: grid, cells: [100, 100]}
emitter: {name: iso-line, iso_sigma: 0.0314, line_sigma: 0.314}
batch_size: 128
generations: 1000
log_every: 100
