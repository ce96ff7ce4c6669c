"""The exported graph: the rollout traced to ONNX, its parity against torch, its model card."""
