"""Control: following a route with the base (pure, synchronous, SI units)."""
