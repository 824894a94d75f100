"""What the columns of the trials table mean: one legend for `hotswarm trials --help` and summary.txt."""

COLUMN_LEGEND = """Columns:
  rules      the protocol of the regular agents' replicas (shown when --rules names several)
  env, sit   environment (open, obstacles) and situation (A: no Byzantine agent; A-f: B's n-k regular
             agents alone; B: k Byzantine, with consensus; C: k Byzantine, without consensus)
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
  kB/ag      kilobytes (1000 bytes) sent per agent in a trial, mean
Comparisons (under the table, per environment):
  B<max A    share of B trials that took fewer rounds than A's slowest trial (the paper's claim)
  B/A        mean rounds of B over mean rounds of A (the paper's comparison)
  A-f/A      mean A-f over mean A: what the k lost explorers cost
  B/A-f      mean B over mean A-f: what consensus under k Byzantine members costs, the explorers aside"""
