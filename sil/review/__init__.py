"""The review report: a static HTML site (``ctrlgen report``) built from the public outputs of
the other stages: the design, the plans, the generated tree and its manifest, the thesis table,
the SIL results, and the embedded target table when the tools are installed."""
