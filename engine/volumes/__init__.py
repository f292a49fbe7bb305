"""Volumes at scale: sweeps reprocessed as parallel Dask tasks into OME-Zarr
(``reprocess``) and the napari reader of sac's folders (``napari_reader``, manifest
``napari.yaml``). Nothing here imports napari: napari imports the reader."""
