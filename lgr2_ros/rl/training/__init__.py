"""The one training loop (trainer, checkpoints, metrics CSV), demonstration starts, the SAC benchmark."""
