"""The README sweep in napari's 3D view, from the side, for docs/files.md.

    xvfb-run -a -s "-screen 0 1280x1024x24" env QT_API=pyside6 QT_QPA_PLATFORM=xcb \\
        .venv/bin/python scripts/screenshot_napari_sweep.py out/sweep docs/images/napari-sweep-3d.png

Opens the sweep through sac's napari reader (napari's own ``viewer.open``), shows the
cross-sections only, and saves the canvas. napari needs OpenGL: run it on a display (Xvfb).
"""

import sys


def main(sweep: str, png: str) -> int:
    import imageio.v3 as iio
    import napari

    viewer = napari.Viewer(show=True)           # a drawn canvas: screenshots need it
    viewer.window._qt_window.resize(1000, 800)
    viewer.open(sweep, plugin="sac-confocal")
    for layer in viewer.layers:
        layer.visible = layer.name == "cross-sections"
    viewer.dims.ndisplay = 3
    angles = (0, 70, 20)                        # from the side: depth z across, y down
    viewer.camera.angles = angles
    viewer.reset_view()
    viewer.camera.angles = angles
    viewer.scale_bar.visible = True
    viewer.axes.visible = True
    iio.imwrite(png, viewer.screenshot(canvas_only=True))
    viewer.close()
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
