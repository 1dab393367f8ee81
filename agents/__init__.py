"""One robot: pure control maths and the thin process shell that wires it to Zenoh."""
