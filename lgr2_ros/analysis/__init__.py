"""Statistics and a self-contained HTML page over training results.

``runs`` reads results folders (``summary.csv`` tables and ``metrics.csv`` run folders),
``stats`` computes interquartile means with stratified-bootstrap confidence intervals,
performance profiles and probabilities of improvement (rliable), ``figures`` draws them,
``media`` encodes videos and ``html`` builds the page. Nothing here imports the envs or the
learners: the command that renders policy rollouts hands the frames in.
"""
