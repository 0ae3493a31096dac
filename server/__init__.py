"""The FastAPI mission server, its mission runner and the `seek` command line."""
