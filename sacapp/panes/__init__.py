"""The main window's panes, one file each: the docks (acquisition, patterns, bench, matte,
projector, sessions) and the central tabs (live, results, sweep). Widgets only: their controllers
(``sacapp.controllers``) drive them from the lab model. A new dock is a widget in a new file
here, added with ``sacapp.layout.add_dock``."""
