"""The main window's panes, one file each: the docks (acquisition, patterns, bench, matte,
projector, sessions) and the central tabs (live, results, sweep). Widgets only: the window
wires them to the lab model (``sacapp.main_window``). A new dock is a widget in a new file
here, added with ``sacapp.layout.add_dock``."""
