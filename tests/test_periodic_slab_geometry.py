"""The slab geometry of a periodic slab axis (decomposition/slab.py), without MPI: the first and the last rank
are neighbours across the faces of the box, ghosts sent across a face carry the period as their shift, and the
outer slabs, which end at the faces, must be a halo wide too."""
from __future__ import annotations

import numpy as np

from decomposition.slab import cyclic_neighbours, ghost_sends, halo_masks, narrow_slabs, ring_distance

BOX = (0.0, 1.0)


def test_neighbours_round_the_ring():
    assert cyclic_neighbours(0, 4) == (3, 1) and cyclic_neighbours(3, 4) == (2, 0)
    assert cyclic_neighbours(0, 2) == (1, 1)
    assert ring_distance(0, 3, 4) == 1 and ring_distance(0, 2, 4) == 2 and ring_distance(1, 1, 4) == 0


def test_outer_slabs_send_across_the_faces():
    bounds = np.array([0.25, 0.5, 0.75])
    coord = np.array([0.01, 0.2, 0.24, 0.26, 0.99])
    assert not halo_masks(coord, 0, bounds, 0.05)[0].any()          # open: rank 0 has no lower neighbour
    # periodic: rank 0 sends x < lo + h to rank 3
    assert halo_masks(coord, 0, bounds, 0.05, BOX)[0].tolist() == [True, False, False, False, False]
    assert halo_masks(np.array([0.99, 0.8]), 3, bounds, 0.05, BOX)[1].tolist() == [True, False]
    assert not halo_masks(np.array([0.99]), 3, bounds, 0.05)[1].any()  # open: the outer slab sends nothing


def test_ghosts_across_a_face_carry_the_period():
    bounds = np.array([0.5])
    coord = np.array([0.02, 0.3, 0.49])
    send, shift = ghost_sends(coord, 0, 2, bounds, np.full(3, 0.05), BOX, axis=1)
    # to rank 1, first as its upper neighbour (across the face: shifted by +L along y), then as its lower
    assert send == {1: send[1]} and send[1].tolist() == [0, 2]
    assert shift[1].tolist() == [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]
    send, shift = ghost_sends(np.array([0.98, 0.52]), 1, 2, bounds, np.full(2, 0.05), BOX, axis=0)
    assert send[0].tolist() == [1, 0] and shift[0].tolist() == [[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    send, shift = ghost_sends(coord, 0, 2, bounds, np.full(3, 0.05), None, axis=0)
    assert shift is None and send[1].tolist() == [2]                  # open: no wrap, no shift


def test_outer_slabs_narrower_than_the_halo():
    bounds = np.array([0.03, 0.5])
    assert narrow_slabs(bounds, 0.05).tolist() == []                  # open: the outer slabs are infinite
    assert narrow_slabs(bounds, 0.05, BOX).tolist() == [0]
    assert narrow_slabs(np.array([0.5, 0.98]), 0.05, BOX).tolist() == [2]
