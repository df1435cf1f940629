"""One module per CLI command; see ``ganvo_lite/__main__.py``."""
