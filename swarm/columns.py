"""What the columns of the trials table mean: one legend for `hotswarm trials --help` and summary.txt."""

COLUMN_LEGEND = """Columns:
  env, sit   environment (open, obstacles) and situation (A: no Byzantine agent; B: k Byzantine, with
             consensus; C: k Byzantine, without consensus)
  trials     trials run
  mean, median, p10, p90
             rounds to the goal over the trials (a failed trial counts its failure bound)
  fail       share of trials that missed the goal: still running at the failure bound, or (B) a
             false target confirmed
  ratio      mean of rounds / lower bound (the shortest start-to-target path, in moves)
  false      false completions, summed: a target confirmed (B) or reported (C) at a cell that is not it
  lat        consensus latency: mean rounds from an agent's sighting report to its commit (- in C,
             which has no consensus, or when no sighting was committed)
  msgs/ag    messages sent per agent in a trial, mean
  kB/ag      kilobytes (1000 bytes) sent per agent in a trial, mean"""
