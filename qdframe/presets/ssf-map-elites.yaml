# MAP-Elites on the QD suite's self-similar function, QDax's ssf_v0_param_size_1 (for _2: --set
# env.dimension=2): the measure, the norm but for ever wider plateaus, on a grid of 100 cells over
# QDax's [0, 1000] (QDax's QD-suite grid), fitness always 1 (the QD score counts the filled cells).
# Every solution starts at the origin, QDax's start. The iso-line sigmas are QDax's iso-line defaults
# (0.005, 0.05 on a unit box) scaled to the box solutions are drawn from, [-1000, 1000]; QDax's
# QD-suite test runs 0.05 and 0.1 unscaled, with which a run stays in its first cell. The plateaus
# are the task: with these sigmas MAP-Elites stalls before the one from 97 to 152.
env: {name: ssf, dimension: 1}
policy: {name: vector, init: centre}
scorer: {name: function}
descriptor: {name: measures}
archive: {name: grid, cells: [100]}
emitter: {name: iso-line, iso_sigma: 10.0, line_sigma: 0.05}
batch_size: 128
generations: 1000
log_every: 100
