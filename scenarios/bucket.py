"""How a segregation bucket's content leaves it: the parts it is released in and when (pure functions).

The bucket is not modelled (:mod:`scenarios.segregation`): its content is placed in the bucket's volume and
released there in ``parts`` parts, each at its own time after the dump's, at ``release_speed`` away from the
side wall.

``"bottom"`` (:func:`bottom_parts`): layers by height, the lowest first, ``release_time / parts`` s apart (a
bucket emptied from its bottom); part k at k T / N.

``"tip"`` (:func:`tip_parts`): the bucket tipped down the slope, turning at a constant rate about the
horizontal line through its down-slope rim (the lip, at u = R from the bucket's axis along the side wall's
normal n, height z_rim), the mouth towards the slope. In the bucket's frame a particle at distance u down the
slope from the axis and height z is lifted above the lip's level once the bucket has turned by

    theta = atan2(z_rim - z, R - u)        (0 < theta < 90 deg),

so the content near the rim on the wall side (where the bucket's back rises) leaves first and the bottom of
the content at the lip last. The particles are sorted by theta and split into ``parts`` parts of equal
count; part k leaves when the bucket reaches the angle of its first particle, theta_k = min theta over the
part. The bucket turns from theta_0 (the dump's time, when the first part leaves) to 90 deg over
``release_time`` T, so part k leaves at

    t_k = T (theta_k - theta_0) / (90 deg - theta_0).
"""
from __future__ import annotations

import math

import numpy as np


def bottom_parts(x, parts: int, release_time: float) -> list:
    """(indices, time after the dump in s) of each part, by height, the lowest first (module docstring)."""
    order = np.argsort(np.asarray(x, float)[:, 2], kind="stable")
    return [(i, k * release_time / parts) for k, i in enumerate(np.array_split(order, parts))]


def tip_angles(x, axis_xy, downslope, radius: float, z_rim: float) -> np.ndarray:
    """theta (rad) at which the tipping bucket lifts each particle above its lip (module docstring): ``x``
    (n, 3) centres, ``axis_xy`` the bucket's axis, ``downslope`` the side wall's unit normal, ``radius`` the
    bucket's (m), ``z_rim`` its rim's height (m)."""
    x = np.asarray(x, float)
    n = np.asarray(downslope, float)[:2]
    u = (x[:, :2] - np.asarray(axis_xy, float)) @ (n / np.linalg.norm(n))
    return np.arctan2(z_rim - x[:, 2], radius - u)


def tip_parts(x, axis_xy, downslope, radius: float, z_rim: float, parts: int, release_time: float) -> list:
    """(indices, time after the dump in s) of each part of a tipped bucket (module docstring)."""
    theta = tip_angles(x, axis_xy, downslope, radius, z_rim)
    order = np.argsort(theta, kind="stable")
    split = [i for i in np.array_split(order, parts) if i.size]  # fewer particles than parts: one each
    first = [float(theta[i].min()) for i in split]
    span = 0.5 * math.pi - first[0]
    return [(i, release_time * (t - first[0]) / span) for i, t in zip(split, first)]
