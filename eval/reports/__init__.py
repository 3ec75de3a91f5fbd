"""Reading results back: the report of a run or sweep, the comparison of two runs, the replay
of one trial."""
