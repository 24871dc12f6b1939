"""`sma-cosim`: argument checks and one module per command group."""
