"""The realization stage: each controller's step as a program of sum-of-products assignments, and its rest point."""
