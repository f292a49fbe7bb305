"""Run under Xvfb by test_napari.py: napari opens each folder through its own viewer.open with
our plugin, and prints one JSON line per layer; then the NaN check and the 3D screenshot.

argv[1]: JSON {"folders": {kind: path}, "shot": png path, "samples": [sample keys]}
"""

import json
import sys

import numpy as np


def describe(layer) -> dict:
    data = layer.data[0] if layer.multiscale else layer.data
    return {"type": type(layer).__name__, "name": layer.name, "shape": list(data.shape),
            "levels": len(layer.data) if layer.multiscale else 1,
            "scale": [float(v) for v in layer.scale], "translate": [float(v) for v in layer.translate],
            "units": [str(u) for u in layer.units], "colormap": getattr(layer.colormap, "name", None),
            "dtype": str(data.dtype)}


def main() -> int:
    import napari

    job = json.loads(sys.argv[1])
    viewer = napari.Viewer(show=True)       # shown on the Xvfb display: screenshots need a drawn canvas
    viewer.window._qt_window.resize(1000, 800)
    for kind, path in job["folders"].items():
        viewer.layers.clear()
        viewer.open(path, plugin="sac-confocal")
        for layer in viewer.layers:
            print(json.dumps({"kind": kind, **describe(layer)}), flush=True)
    for sample in job.get("samples", []):
        viewer.layers.clear()
        viewer.open_sample("sac-confocal", sample)
        for layer in viewer.layers:
            print(json.dumps({"kind": f"sample {sample}", **describe(layer)}), flush=True)

    # NaN transparent: a white sheet under the depth map shows through exactly where it is NaN
    viewer.layers.clear()
    viewer.open(job["folders"]["sweep"], plugin="sac-confocal")
    depth = viewer.layers["depth map"]
    for layer in list(viewer.layers):
        layer.visible = layer is depth
    white = viewer.add_image(np.ones(depth.data.shape, np.float32), scale=depth.scale,
                             translate=depth.translate, colormap="gray", contrast_limits=(0, 1))
    viewer.layers.move(viewer.layers.index(white), 0)
    viewer.dims.ndisplay = 2
    viewer.reset_view()
    shot = viewer.screenshot(canvas_only=True)[..., :3].astype(int)
    inside = shot.sum(axis=2) > 0                      # the map's area (the canvas is black)
    nan = float(np.isnan(np.asarray(depth.data)).mean())
    print(json.dumps({"nan_fraction": nan,
                      "white_fraction": float(np.all(shot[inside] >= 250, axis=1).mean())}), flush=True)

    # the 3D view of the cross-sections at physical scale
    viewer.layers.remove(white)
    for layer in viewer.layers:
        layer.visible = layer.name == "cross-sections"
    viewer.dims.ndisplay = 3
    angles = (0, 70, 20)              # from the side: z (depth) across, y down
    viewer.camera.angles = angles
    viewer.reset_view()
    viewer.camera.angles = angles
    viewer.scale_bar.visible = True
    viewer.axes.visible = True
    import imageio.v3 as iio

    image = viewer.screenshot(canvas_only=True)
    iio.imwrite(job["shot"], image)
    print(json.dumps({"shot": job["shot"], "mean": float(image[..., :3].mean()),
                      "scale_bar_unit": str(viewer.scale_bar.unit)}), flush=True)
    viewer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
