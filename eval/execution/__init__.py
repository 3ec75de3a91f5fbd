"""Running trials: batches for the backend, local worker processes, a Ray cluster, and the one
dispatcher (``dispatch.run_trials``) that chooses between them."""
