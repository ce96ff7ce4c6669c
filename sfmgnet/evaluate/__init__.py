"""The evaluation harness: protocol windows, metrics, predictors, tables."""
