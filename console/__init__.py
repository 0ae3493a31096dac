"""The viser 3D operator console (talks to the server over REST and the event stream)."""
