"""The blocks of the rate loop, each with a linear and a compiled face (``base``)."""
