"""Byzantine strategies, network adversaries, the mutant corpus and replayable schedules.

Importing the package does nothing else: `registry.py` names every strategy and network adversary.
"""
