# MAP-Elites (iso-line) with AURORA's learned descriptor: an LSTM autoencoder's 5-d code of every 10th observation, in an unstructured archive (l = 0.2).
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64]}
descriptor: {name: autoencoder, network: lstm, latent: 5, every: 10}
archive: {name: unstructured, capacity: 1024, threshold: 0.2}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 3000
log_every: 100
