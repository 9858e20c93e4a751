# The paper's question on QD-RL's benchmark suite, at a size this project's 2-core CPU runs: does the
# generic occupancy descriptor do as well as each task's own? Iso-line MAP-Elites on QDax's seven Brax
# suite tasks (the *-me presets: QDax's examples/mapelites.ipynb, batch 100, 64x64 policies, 1024 CVT
# niches, a fresh reset per evaluation), with the task's own descriptor (feet contacts, or the final
# x-y position) and with the occupancy measure over 501 state-action bins (1024 Dirichlet(1) niches,
# as the paper's archive). 3 seeds (0-2, fixed before any run), 100-step episodes as in QDax's
# example, but 150 generations where QDax runs 1000: these are CPU sizes, not QDax's.
#
# Sizing (benchmarks/versus_qdax.py, commit 8066783, one process alone): an ant_omni generation at these
# sizes takes 0.75 s for one seed, walker2d_uni 0.28 s; the humanoid, 244 observations, is slower. The
# 14 groups (3 seeds side by side as one program) come to about 2 hours with their compiles. Tasks run
# cheap first, so that a stopped study has its records for the most tasks; it resumes where it stopped.
# Results: docs/results/qdax-suite-cpu. Paper-scale: studies/qdax-suite.yaml (an accelerator's work).
name: qdax-suite-cpu
output_dir: runs/studies/qdax-suite-cpu
records: docs/results/qdax-suite-cpu/records
seeds: 0-2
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
    set: {generations: 150}
  - name: occupancy
    configs: *suite
    set:
      generations: 150
      descriptor: {name: occupancy, bins: 501, parts: state-action}
      archive: {name: cvt, centroids: 1024, generator: dirichlet}
