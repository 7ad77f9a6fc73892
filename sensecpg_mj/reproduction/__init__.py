"""Reproducing the paper: the plan of runs, the step-height sweep, the paper's numbers,
and the report that compares them (`sensecpg reproduce`, `sensecpg sweep-step`,
`sensecpg report`)."""
