"""The paper's experiment and the figures of a run (offline or recorded)."""
