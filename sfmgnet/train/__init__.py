"""Training SFMGNet on the synthetic crowd: samples and the staged trainer."""
