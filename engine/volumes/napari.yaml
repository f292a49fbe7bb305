# npe2 manifest of sac's napari reader (entry point "napari.manifest" in pyproject.toml).
# The reader claims a folder only when engine.volumes.napari_reader.folder_kind knows it.
name: sac-confocal
display_name: sac synthetic aperture confocal
contributions:
  commands:
    - id: sac-confocal.get_reader
      python_name: engine.volumes.napari_reader:get_reader
      title: Open a sac session, sweep, result, live folder or volume store
    - id: sac-confocal.sample_relief
      python_name: engine.volumes.napari_reader:sample_relief
      title: The relief scene on the simulated demo bench
    - id: sac-confocal.sample_camera_frame
      python_name: engine.volumes.napari_reader:sample_camera_frame
      title: A camera frame of the simulated demo bench
  readers:
    - command: sac-confocal.get_reader
      filename_patterns: ["*"]
      accepts_directories: true
  sample_data:
    - key: relief
      display_name: relief, true depth map (simulated demo bench)
      command: sac-confocal.sample_relief
    - key: camera-frame
      display_name: soldier, floodlit camera frame (simulated demo bench)
      command: sac-confocal.sample_camera_frame
