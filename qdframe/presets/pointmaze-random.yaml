# Random niching: a 1-d grid over [0, 1] filled by uniform draws ("ME, Random").
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64]}
descriptor: {name: random, k: 1}
archive: {name: grid, cells: [1001]}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 3000
log_every: 100
