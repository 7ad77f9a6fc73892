"""Training: presets of the paper's experiments, the PGPE loop, run folders, evaluation."""
