"""What a pane draws over its image stays readable (offscreen)."""

import numpy as np


def test_the_scale_bar_reads_on_a_white_image(qtbot):
    """The "10 mm" label is white on a dark box: on the white tiles of a pattern the old grey
    bar and light text had no dark pixel around them (unreadable)."""
    from sacapp.imaging import ImagePane

    pane = ImagePane("p", "Pattern")
    qtbot.addWidget(pane)
    pane.resize(170, 160)  # the pattern thumbnail's size at 1280x800
    pane.show()
    pane.set_levels(0.0, 1.0)  # drawn white (auto levels of a constant image draw it black)
    pane.set_px_mm(0.5)
    pane.show_image(np.ones((120, 160), np.float32))
    qtbot.waitUntil(lambda: pane.scale_bar is not None and pane.graphics.width() > 100)
    text = pane.scale_bar.text
    assert text.toPlainText() == "10 mm"
    picture = pane.graphics.grab().toImage()
    box = text.mapRectToScene(text.boundingRect()).toRect()
    # inside the view, also in a small pane (the label of a short bar stuck out: "10 mn")
    assert pane.view_box.sceneBoundingRect().contains(text.mapRectToScene(text.boundingRect()))
    light = np.array([[picture.pixelColor(x, y).lightness() for x in range(box.left(), box.right())]
                      for y in range(box.top(), box.bottom())])
    # the box: most of it dark; the glyphs: a few per cent white. Measured: 82 % of the box
    # below lightness 100, 5.7 % above 200 (pyqtgraph's grey bar: 0 % below 100, 99 % above
    # 200, all 200-255); thresholds 1.5x inside the measured figures.
    assert (light < 100).mean() > 0.55 and (light > 200).mean() > 0.038, (light.min(), light.max())
