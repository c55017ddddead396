"""Planning: occupancy grids and map files, the navigation graph (SPEC section 8), routes."""
