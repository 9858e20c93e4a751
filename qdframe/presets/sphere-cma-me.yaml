# CMA-ME on the 100-d sphere: pyribs' CMA-ME emitters (two-stage improvement ranking, filter
# selection, restart when nothing was admitted) over the 100 x 100 grid without annealing (learning
# rate 1, threshold_min -inf: plain MAP-Elites elites, with pyribs' count of admitted candidates, which
# filter selection takes its parents from); sizes as sphere-cma-mae.
base: sphere-cma-mae
archive: {learning_rate: 1.0, threshold_min: -.inf}
emitter: {ranking: two-stage-improvement, selection: filter, restart: no-improvement}
