"""Layer 0: what every layer shares: value checks and the one-line configuration errors (``validation``)."""
