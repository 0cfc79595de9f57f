"""The generated C on embedded targets: toolchains, test vectors, emulated runs, cost, firmware examples."""
