"""Running studies: headless experiments, lab sessions, reports and the ``driverloop`` command line."""
