"""The sacapp entry point picks X11 on Wayland desktops so the projector window can be placed."""

from sacapp.main import prefer_x11


def test_wayland_desktop_runs_on_xcb_unless_the_user_chose():
    env = {"WAYLAND_DISPLAY": "wayland-0", "DISPLAY": ":0"}
    prefer_x11(env)
    assert env["QT_QPA_PLATFORM"] == "xcb"
    chosen = {"WAYLAND_DISPLAY": "wayland-0", "DISPLAY": ":0", "QT_QPA_PLATFORM": "wayland"}
    prefer_x11(chosen)
    assert chosen["QT_QPA_PLATFORM"] == "wayland"
    no_xwayland = {"WAYLAND_DISPLAY": "wayland-0"}
    prefer_x11(no_xwayland)
    assert "QT_QPA_PLATFORM" not in no_xwayland
