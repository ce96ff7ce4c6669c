"""ONNX export of the trained rollout and its parity checks (a later issue)."""
