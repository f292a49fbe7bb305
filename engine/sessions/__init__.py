"""Sessions on disk: a manifest, the frames as they arrived and an append-only journal."""
