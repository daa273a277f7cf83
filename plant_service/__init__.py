"""Plant service: aircraft models, faults, the plant core (clock master) and its bus node."""
