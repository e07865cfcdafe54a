"""Target sources from outside the process: a perception stack's target positions (protocol adapters only)."""
