"""TLA+ twins of the examples, and a runner for TLC (tla2tools.jar) that reads its -tool output."""
