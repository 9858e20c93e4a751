# MAP-Elites with the iso-line GA on QDax's ant_omni: walker2d-uni-me's settings on this task, with the final x-y position as descriptor.
base: walker2d-uni-me
env: {name: ant-omni, episode_length: 100}
descriptor: {name: last-position}
