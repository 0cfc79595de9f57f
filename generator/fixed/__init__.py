"""The fixed-point stage: formats, integer coefficients, proven ranges and error bounds (the plan), and the bit-true model that runs the plan's integers."""
