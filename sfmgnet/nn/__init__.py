"""SFMGNet in torch: features, the paper's four modules and recombination, the real-data
model (the kinematic estimate and the calibrated forces), the rollout, weights files. The
rollout is what model_export/ traces into the ONNX graph."""
