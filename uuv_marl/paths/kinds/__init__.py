"""One module per path kind."""
