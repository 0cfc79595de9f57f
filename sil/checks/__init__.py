"""Checks of the generated C by other tools: Frama-C Eva and WP, MISRA C (cppcheck), the sanitizers."""
