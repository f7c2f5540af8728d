"""Evaluation seed ranges, apart so that no figure is measured on the episodes a run was judged on.

The trainer's periodic evaluations (curves, best-checkpoint choices) reset episode i with
EVAL_SEED + i, the same set for every run; held-out figures (``lgr2 evaluate``, the
benchmarks' fresh episodes) use HELD_OUT_SEED + i. Training episodes are seeded by a hash of
(run seed, episode) over 2**32 (``trainer.episode_seed``), so they almost never land in either.
"""

EVAL_SEED = 1_000_000
HELD_OUT_SEED = 2_000_000
