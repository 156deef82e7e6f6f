"""Hardware backends behind one interface (base.py)."""
