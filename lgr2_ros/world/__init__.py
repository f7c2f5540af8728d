"""World and task facts every other layer reads: the Fetch-frame workspace, the maze's layout and
routes, one TaskSpec per task. Depends on numpy only."""
