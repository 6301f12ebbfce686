"""Scene variants around the robot: flat, slats, slope, soft, sliding.

Every ground geom gets contact priority 1 so that its friction and softness
(from the sim parameters) govern the foot contacts.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bruce_common.params import ParamValues

GROUND_PRIORITY = 1
SLAT_REGION_X = (0.25, 4.0)  # m, where slats are scattered (the robot starts at x = 0)
SLAT_REGION_Y = (-0.6, 0.6)
SLAT_COUNT = 60
RAMP_START_X = 0.3  # m
RAMP_HALF = (2.0, 1.0, 0.05)  # m, half sizes of the ramp box
BOARD_HALF = (0.18, 0.30, 0.005)  # m, sliding boards
BOARD_COUNT = 8
BOARDS_START_X = 0.15  # m, clear of the toes (x = 0.09) at the start
BOARD_MASS = 0.3  # kg


def _ground_geom(body, params: ParamValues, name: str, timeconst: float | None = None, **kw):
    g = body.add_geom(name=name, **kw)
    g.contype = 0
    g.conaffinity = 1
    g.priority = GROUND_PRIORITY
    g.condim = 3
    g.friction = [params.friction, 0.005, 0.0001]
    g.solref = [timeconst or params.contact_timeconst, params.contact_dampratio]
    g.rgba = [0.55, 0.6, 0.65, 1.0]
    return g


def build_scene(spec: mujoco.MjSpec, params: ParamValues) -> list[str]:
    """Add the ground and the terrain of ``params.terrain`` to the robot spec.
    Returns the names of the terrain bodies with free joints (sliding boards)."""
    world = spec.worldbody
    terrain = params.terrain
    light = world.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0, -1])
    light.castshadow = False
    floor_tc = params.soft_timeconst if terrain == "soft" else None
    _ground_geom(world, params, "floor", floor_tc, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1])
    free_bodies: list[str] = []
    if terrain == "slats":
        rng = np.random.default_rng(params.terrain_seed)
        h = params.terrain_height
        for i in range(SLAT_COUNT):
            x = rng.uniform(*SLAT_REGION_X)
            y = rng.uniform(*SLAT_REGION_Y)
            hx = rng.uniform(0.02, 0.08)
            hy = rng.uniform(0.05, 0.25)
            yaw = rng.uniform(-0.3, 0.3)
            _ground_geom(world, params, f"slat_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=[hx, hy, h / 2], pos=[x, y, h / 2],
                         quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    elif terrain == "slope":
        theta = math.radians(params.slope_deg)
        hx, hy, hz = RAMP_HALF
        # Rotation about y by -theta raises +x. Top-surface start edge at (RAMP_START_X, 0, 0).
        rot = np.array([[math.cos(theta), 0, -math.sin(theta)], [0, 1, 0],
                        [math.sin(theta), 0, math.cos(theta)]])
        centre = np.array([RAMP_START_X, 0, 0]) - rot @ np.array([-hx, 0, hz])
        _ground_geom(world, params, "ramp", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz],
                     pos=centre.tolist(), quat=[math.cos(-theta / 2), 0, math.sin(-theta / 2), 0])
    elif terrain == "sliding":
        hx, hy, hz = BOARD_HALF
        for i in range(BOARD_COUNT):
            name = f"board_{i}"
            x = BOARDS_START_X + hx + i * (2 * hx + 0.005)
            body = world.add_body(name=name, pos=[x, 0, hz])
            body.add_freejoint(name=f"{name}_free")
            g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz])
            g.mass = BOARD_MASS
            g.contype = 0  # no default contact with the floor or other boards ...
            g.conaffinity = 1  # ... but the feet (contype 1) touch it
            g.priority = GROUND_PRIORITY
            g.friction = [params.friction, 0.005, 0.0001]
            g.solref = [params.contact_timeconst, params.contact_dampratio]
            g.rgba = [0.8, 0.7, 0.5, 1.0]
            # ... and the board slides on the floor with the low friction of an explicit pair.
            spec.add_pair(geomname1=name, geomname2="floor", condim=3,
                          friction=[params.sliding_friction, params.sliding_friction, 0.005,
                                    0.0001, 0.0001])
            free_bodies.append(name)
    return free_bodies
