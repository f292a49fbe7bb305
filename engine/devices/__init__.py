"""Device ports (``Camera``, ``Projector``) and their adapters."""
