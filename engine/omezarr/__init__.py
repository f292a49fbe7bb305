"""Volumes as OME-Zarr (NGFF 0.5, zarr v3): the sweep's cross-section stack, depth map and
confidence, or a result's images, as one store with physical axes in mm, multiscale levels
and zstd-compressed chunks, read by napari, Fiji (MoBIE/N5) and the cloud tools.

``write.VolumeWriter`` stages a store beside its target and moves it into place only when
complete; ``read.open_volume`` opens a store this program wrote (anything else is refused in
one line). See docs/files.md.
"""
