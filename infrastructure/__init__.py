"""Plumbing below adversaries and model_check: GC pause, interning, executors, JSON files, input errors.

Nothing here knows about the protocol, and nothing here imports another package of this project.
"""
