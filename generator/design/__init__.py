"""The design stage: config -> float designs (plant model, sampling, the thesis's controllers, their float reference steps, the thesis reproduction table)."""
