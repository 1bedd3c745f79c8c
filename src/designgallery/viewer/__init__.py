"""The browser viewer: a read-only server for one gallery folder and the static interfaces.

``start_server(folder)`` serves in a background thread (tests, notebooks); ``serve(folder)``
blocks until Ctrl-C (the ``designgallery serve`` command). See docs/viewer.md.
"""
from .server import STATIC, ViewerServer, serve, start_server

__all__ = ["start_server", "serve", "ViewerServer", "STATIC"]
