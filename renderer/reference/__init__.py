"""Exact CPU reference renderer (the ``reference`` extra, Embree through embreex).

Same camera and shading model as the rasterizer, with ray-cast primary visibility and exact
shadow rays: the ground truth of shadow tests, shadowed-SH transfer and ``luces quality``.
See docs/reference.md.
"""
from .raycast import OFFSET, Hits, RayScene, sphere_directions
from .shade import Reference, cone_factor, render, surface_terms

__all__ = ["OFFSET", "Hits", "RayScene", "sphere_directions", "Reference", "cone_factor", "render",
           "surface_terms"]
