"""SFMGNet in torch: features, the four modules and the recombination, the rollout.

This is the graph a later issue exports to ONNX.
"""
