"""The human in the loop: error bins W, Markov chains Q, their estimators, driver
profiles, and synthetic drivers that plug into :class:`sim.protocols.Driver`."""
