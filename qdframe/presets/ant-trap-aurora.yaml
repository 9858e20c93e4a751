# PGA-Aurora on Ant-Trap at the paper's scale: an LSTM autoencoder's 5-d code of every 10th observation (its first 25 coordinates), unstructured archive (l = 0.2).
env: {name: ant-trap}
policy: {name: mlp, hidden: [256, 256], init: lecun-uniform}
descriptor: {name: autoencoder, network: lstm, latent: 5, every: 10}
archive: {name: unstructured, capacity: 1024, threshold: 0.2}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [256, 256]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 128
generations: 1000
log_every: 10
