# MAP-Elites on the QD suite's deceptive evolvability, QDax's deceptive_evolvability_v0: a point of
# [24.9, 244.9]^2 as the genotype, its measure (two Gaussian bumps) on a grid of 100 cells (QDax's
# QD-suite grid), fitness always 1 (the QD score counts the filled cells). Every solution starts at
# one point, as in QDax (its start is the saddle point between the bumps, here the box's centre). The
# iso-line sigmas are QDax's iso-line defaults (0.005, 0.05 on a unit box) scaled to the box; QDax's
# QD-suite test runs 0.05 and 0.1 unscaled, with which a run stays at 2 cells: a step that small
# changes the measure by less than a cell, and the constant fitness never replaces an elite.
env: {name: deceptive-evolvability}
policy: {name: vector, init: centre}
scorer: {name: function}
descriptor: {name: measures}
archive: {name: grid, cells: [100]}
emitter: {name: iso-line, iso_sigma: 1.1, line_sigma: 0.05}
batch_size: 128
generations: 1000
log_every: 100
