"""Projector frames: reference-plane images warped into every virtual projector and coalesced
into the physical projectors' frames, at the reference plane or refocused to another depth."""

from engine.projection.compose import compose_projector_frame, region_masks, warp_to_region

__all__ = ["compose_projector_frame", "region_masks", "warp_to_region"]
