"""Learning: the SAC core (``core``), the algorithms (``algos``), and the one training loop (``training``).

Dependencies point one way: core <- algos <- training.
"""
