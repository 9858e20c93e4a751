# pointmaze-dcrl-custom at pointmaze-authors-pga-custom's settings (the paper authors' notebook, QDax
# pull request #240): the GA half's iso-line at iso 0.05 / line 0.1, a fresh random start per
# evaluation, 2000 generations.
base: pointmaze-dcrl-custom
scorer: {random_starts: true}
emitter: {iso_line: {iso_sigma: 0.05, line_sigma: 0.1}}
generations: 2000
