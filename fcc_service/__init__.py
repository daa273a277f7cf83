"""Flight-control computer: the discrete-time MRAC of dissertation §7.3, its design checks, its node."""
