"""The prediction service (FastAPI). Built in a later issue; importable now so the layout is fixed.

It may import ``sfmgnet.engine`` and ``sfmgnet.goals`` but never torch.
"""
