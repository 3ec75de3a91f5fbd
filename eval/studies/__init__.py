"""Studies over run fields: grid sweeps (resumable) and Optuna tuning."""
