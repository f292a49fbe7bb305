"""One controller per dock page or tab: its pane, its jobs and the part of the model it drives.

A controller is built by ``sacapp.main_window.MainWindow`` with the panes it drives and the
window's shared services (``window.model``, ``window.tasks``, ``window.images``, the messages
``info``/``error``/``attempt``); it talks to the others only through the Qt signals the window
connects, and the window's tick calls its ``refresh``. Controllers hold no science: every
image and number comes from ``engine.lab``.
"""
