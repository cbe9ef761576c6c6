"""Walkable space: where the walker can go, in the ground frame, decided from each DepthGrid.

Every guidance encoder (varde-belt, ring-belt, lechal, freespace, nearest, ...) decides from this
layer instead of reading the grid as an image of cells. The model of a careful human guide:

- the walker's body is a corridor ``Body.width_m`` wide (about 0.6 m) along a heading on the
  ground; an obstacle counts when its height span overlaps [``min_height_m``, ``head_height_m``];
- a heading's *free distance* is how far along it the corridor is clear (:meth:`Space.free_m`);
- a gap is its clearance *across* the heading on the ground, so "is this opening at least 0.9 m
  wide" is "is a 0.9 m wide corridor through it free" (:meth:`Space.free_m` with ``width_m``);
- unknown keeps three meanings (:mod:`sonify.walkable.space`): free sky or out of view; blocks at
  G where the ground is seen clear only to G; blocks where nothing is known;
- an obstacle that leaves the view while being approached is remembered until it would have been
  passed (:mod:`sonify.walkable.memory`);
- alerts fire after a hold, repeat while their condition lasts and re-arm only after it has been
  clear for a while (:mod:`sonify.walkable.alerts`).

It imports only the contracts (a leaf above :mod:`sonify.grid`), so a plug-in can build on it.
"""

from sonify.walkable.alerts import Alert
from sonify.walkable.memory import Memory
from sonify.walkable.space import (HOLE, KINDS, OBSTACLE, REMEMBERED, UNKNOWN, UNSEEN, Body, Footprints, Space,
                                   footprints, walkable)

__all__ = ["Alert", "Body", "Footprints", "HOLE", "KINDS", "Memory", "OBSTACLE", "REMEMBERED", "Space", "UNKNOWN",
           "UNSEEN", "footprints", "walkable"]
