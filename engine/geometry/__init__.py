"""Pinhole devices, planes, reflections and plane-induced homographies.

Conventions (stated once, used everywhere):

- World coordinates are right-handed, in millimetres.
- A device's pose is ``device_from_world = (R, t)``: ``X_dev = R @ X_world + t``. ``R`` is
  orthogonal; ``det(R) = -1`` for a device seen in a mirror (a reflection).
- Device coordinates: +x along image columns, +y along image rows, +z forward.
- Images are arrays indexed ``(row, col)``. Homographies are 3x3 and act on homogeneous
  pixel coordinates ``(col, row, 1)``, OpenCV's order, so they can be handed to
  ``cv2.warpPerspective`` unchanged. A homography is named ``dst_from_src``.
"""
