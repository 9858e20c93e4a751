# pointmaze-snapshots as the paper's authors ran it: where the paper's text is silent, the values of their
# public notebook (QDax pull request #240, examples/pgame_occupancy.ipynb): iso-line at iso 0.05 /
# line 0.1, QDax's LeCun-uniform policy draw, a fresh random start per evaluation, 2000 generations.
base: pointmaze-snapshots
policy: {init: lecun-uniform}
scorer: {random_starts: true}
emitter: {iso_sigma: 0.05, line_sigma: 0.1}
generations: 2000
