"""The SAC core: config, networks, agent, normaliser, replays, observation encodings, rollout,
evaluation, policy files."""
