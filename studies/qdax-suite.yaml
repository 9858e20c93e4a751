# studies/qdax-suite-cpu.yaml at QDax's own sizes, for an accelerator: the *-me presets as they are
# (QDax's examples/mapelites.ipynb: 100-step episodes, 1000 generations), 10 seeds (0-9), the task's
# own descriptor against occupancy over 501 state-action bins with 1024 Dirichlet(1) niches.
name: qdax-suite
output_dir: runs/studies/qdax-suite
records: docs/results/qdax-suite/records
seeds: 0-9
methods:
  - name: custom
    configs: &suite
      walker2d-uni: walker2d-uni-me
      hopper-uni: hopper-uni-me
      halfcheetah-uni: halfcheetah-uni-me
      ant-omni: ant-omni-me
      ant-uni: ant-uni-me
      humanoid-omni: humanoid-omni-me
      humanoid-uni: humanoid-uni-me
  - name: occupancy
    configs: *suite
    set:
      descriptor: {name: occupancy, bins: 501, parts: state-action}
      archive: {name: cvt, centroids: 1024, generator: dirichlet}
