"""The camera side of the station port wrappers (settle, frame-id check, recording)."""

from __future__ import annotations


class CameraPassThrough:
    """Mixin: what a wrapper does not define (exposure_s, gain, formats ...) is its wrapped
    ``self.camera``'s, and setting ``exposure_s`` sets the camera's, because the procedure
    brackets exposures through the port it was handed."""

    def __getattr__(self, name):
        return getattr(self.camera, name)

    def __setattr__(self, name, value):
        if name == "exposure_s":
            self.camera.exposure_s = value
        else:
            object.__setattr__(self, name, value)
