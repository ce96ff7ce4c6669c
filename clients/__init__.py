"""Typed clients for the SFMGNet service (a later issue).

Imports neither torch nor sfmgnet internals.
"""
