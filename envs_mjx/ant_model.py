"""Builds every ant scene's MuJoCo model from ``assets/ant.xml`` and a layout.

A layout is plain geometry: fixed wall boxes, raised floor boxes and movable blocks on
slide joints. ``build_model`` adds them to the free-space ant's worldbody together with
explicit contact pairs, so each scene computes only the contacts that can matter:

* the ant's colliders (torso and four feet) against the plane floor (the feet by contype
  bits, the torso by a frictionless pair in ant.xml), the raised floors, the walls and
  the blocks;
* each block against the walls and floors its joints can bring it to.

Wall contacts are frictionless (condim 1, one constraint row instead of four), since the
ant only needs to be stopped by a wall, not to climb it. Adjacent wall cells of HIRO's
grids are merged into the fewest boxes (``grid_boxes``), since MJX evaluates every
candidate pair on every step.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from envs_mjx.base import ASSETS, limit_geom_pairs

COLLIDERS = ("torso", "foot_1", "foot_2", "foot_3", "foot_4")
# HIRO's contacts with movable blocks use a stiff impedance so light blocks do not sink in.
BLOCK_SOLIMP = "0.995 0.995 0.01"
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre and half sizes, in metres."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]

    def lower(self) -> np.ndarray:
        return np.asarray(self.center) - np.asarray(self.half)

    def upper(self) -> np.ndarray:
        return np.asarray(self.center) + np.asarray(self.half)


@dataclasses.dataclass(frozen=True)
class Block:
    """A movable box on one slide joint per axis in ``axes``; ``ranges`` limit each joint
    (displacement from the start, None for unlimited). Joint damping stands in for the
    floor friction that a box held up by its joints does not feel."""

    name: str
    box: Box
    axes: tuple[str, ...]
    ranges: tuple[tuple[float, float] | None, ...]
    mass: float
    damping: float
    # Meet the walls with four small spheres at the box's vertical edges, at mid-height, not
    # with the box: MJX's box-box collider is its costliest (a quarter of Ant Push's frame on
    # a GPU, results/PERF.md), sphere-box among its cheapest. Sound for a block that slides
    # without turning, as tall as the walls and no larger than a wall in x or y: any overlap
    # with such a wall then holds one of the block's corners. Its corners are rounded by
    # CORNER_RADIUS. The box still meets the ant and the floors.
    wall_corners: bool = False


# (small against the block's 7.84 m, large against how far it moves in a step)
CORNER_RADIUS = 0.05


@dataclasses.dataclass(frozen=True)
class Layout:
    walls: tuple[Box, ...] = ()
    floors: tuple[Box, ...] = ()
    blocks: tuple[Block, ...] = ()
    wall_rgba: str = "0.55 0.55 0.6 1"
    # MJX's broad phase: per kind of pair (sphere-box, box-box, ...), narrow-phase only the
    # this many pairs whose bounding spheres are nearest. Sound only where boxes are of
    # similar size (a huge box's bounding sphere makes it look near everywhere): None = all.
    max_geom_pairs: int | None = None


def grid_boxes(rows: list[str], cell: float, origin: tuple[int, int], z: tuple[float, float],
               keep: str = "1", merge: bool = True) -> tuple[Box, ...]:
    """Boxes for the cells of ``rows`` whose character is in ``keep``.

    Cell (i, j) (row i, column j) is centred at (cell*(j - origin_j), cell*(i - origin_i)),
    HIRO's convention that puts the robot's cell at the origin. With ``merge``, runs along a
    row become one box and equal runs in consecutive rows are stacked into one; without, each
    cell is its own box (equal boxes, which MJX's bounding-sphere pruning ranks soundly).
    """
    if not merge:
        oi, oj = origin
        return tuple(Box((cell * (j - oj), cell * (i - oi), (z[0] + z[1]) / 2), (cell / 2, cell / 2, (z[1] - z[0]) / 2))
                     for i, row in enumerate(rows) for j, c in enumerate(row) if c in keep)
    runs: list[tuple[int, int, int, int]] = []  # (row0, row1, col0, col1), inclusive
    open_runs: dict[tuple[int, int], int] = {}
    for i, row in enumerate(rows):
        spans, j = [], 0
        while j < len(row):
            if row[j] in keep:
                k = j
                while k + 1 < len(row) and row[k + 1] in keep:
                    k += 1
                spans.append((j, k))
                j = k + 1
            else:
                j += 1
        nxt = {}
        for span in spans:
            if span in open_runs and runs[open_runs[span]][1] == i - 1:
                r0, _, c0, c1 = runs[open_runs[span]]
                runs[open_runs[span]] = (r0, i, c0, c1)
                nxt[span] = open_runs[span]
            else:
                runs.append((i, i, *span))
                nxt[span] = len(runs) - 1
        open_runs = nxt
    oi, oj = origin
    boxes = []
    for r0, r1, c0, c1 in runs:
        cx = cell * ((c0 + c1) / 2 - oj)
        cy = cell * ((r0 + r1) / 2 - oi)
        boxes.append(Box((cx, cy, (z[0] + z[1]) / 2),
                         (cell * (c1 - c0 + 1) / 2, cell * (r1 - r0 + 1) / 2, (z[1] - z[0]) / 2)))
    return tuple(boxes)


def find_cell(rows: list[str], char: str) -> tuple[int, int]:
    for i, row in enumerate(rows):
        if char in row:
            return i, row.index(char)
    raise ValueError(f"no {char!r} in the grid")


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _reach(block: Block) -> tuple[np.ndarray, np.ndarray]:
    """The box that holds every position the block's joints allow."""
    lo, hi = block.box.lower().astype(float), block.box.upper().astype(float)
    for axis, rng in zip(block.axes, block.ranges):
        k = "xyz".index(axis)
        if rng is None:
            lo[k], hi[k] = -math.inf, math.inf
        else:
            lo[k] += rng[0]
            hi[k] += rng[1]
    return lo, hi


def _overlaps(lo, hi, box: Box, pad: float = 0.05) -> bool:
    return bool(np.all(lo < box.upper() + pad) and np.all(hi > box.lower() - pad))


def build_xml(layout: Layout, torque: float = 150.0, plane: bool = True, torso_floor: bool = True) -> str:
    """The scene's MJCF text: the free-space ant plus ``layout``, with ``torque`` as the
    motors' gear (the action stays in [-1, 1]). ``torso_floor=False`` drops the torso's
    floor contact, for scenes whose episodes end before the torso can reach the floor."""
    root = ET.parse(ASSETS / "ant.xml").getroot()
    root.find("default/motor").set("gear", f"{torque:g}")
    world = root.find("worldbody")
    contact = root.find("contact")
    if not plane:
        world.remove(world.find("geom[@name='floor']"))
    for pair in contact.findall("pair[@geom2='floor']"):
        if not plane or (pair.get("geom1") == "torso" and not torso_floor):
            contact.remove(pair)
    limit_geom_pairs(root, layout.max_geom_pairs)

    def pair(g1, g2, condim, solimp=None):
        attrs = {"geom1": g1, "geom2": g2, "condim": str(condim)}
        if solimp:
            attrs["solimp"] = solimp
        ET.SubElement(contact, "pair", attrs)

    for i, box in enumerate(layout.floors):
        ET.SubElement(world, "geom", name=f"floor_{i}", type="box", pos=_fmt(box.center), size=_fmt(box.half),
                      material="grid")
        for g in COLLIDERS:
            pair(g, f"floor_{i}", 3)
    for i, box in enumerate(layout.walls):
        ET.SubElement(world, "geom", name=f"wall_{i}", type="box", pos=_fmt(box.center), size=_fmt(box.half),
                      rgba=layout.wall_rgba)
        for g in COLLIDERS:
            pair(g, f"wall_{i}", 1)
    for block in layout.blocks:
        body = ET.SubElement(world, "body", name=block.name, pos=_fmt(block.box.center))
        for axis, rng in zip(block.axes, block.ranges):
            attrs = {"name": f"{block.name}_{axis}", "type": "slide", "axis": _fmt(AXES[axis]),
                     "damping": f"{block.damping:g}", "armature": "0", "solimplimit": BLOCK_SOLIMP}
            attrs.update({"limited": "true", "range": _fmt(rng)} if rng else {"limited": "false"})
            ET.SubElement(body, "joint", attrs)
        ET.SubElement(body, "geom", name=block.name, type="box", size=_fmt(block.box.half),
                      mass=f"{block.mass:g}", rgba="0.9 0.5 0.2 1")
        for g in COLLIDERS:
            pair(g, block.name, 3, BLOCK_SOLIMP)
        lo, hi = _reach(block)
        wall_colliders = [block.name]
        if block.wall_corners:
            (hx, hy, _), r = block.box.half, CORNER_RADIUS
            wall_colliders = [f"{block.name}_corner_{k}" for k in range(4)]
            for name, (sx, sy) in zip(wall_colliders, ((1, 1), (1, -1), (-1, 1), (-1, -1))):
                ET.SubElement(body, "geom", name=name, type="sphere", size=f"{r:g}",
                              pos=_fmt((sx * (hx - r), sy * (hy - r), 0.0)), mass="0", rgba="0 0 0 0")
        for i, box in enumerate(layout.walls):
            if _overlaps(lo, hi, box):
                for g in wall_colliders:
                    pair(g, f"wall_{i}", 1, BLOCK_SOLIMP)
        for i, box in enumerate(layout.floors):
            if _overlaps(lo, hi, box):
                pair(block.name, f"floor_{i}", 1, BLOCK_SOLIMP)
    if not len(contact):
        root.remove(contact)
    return ET.tostring(root, encoding="unicode")


def build_model(layout: Layout = Layout(), torque: float = 150.0, plane: bool = True,
                torso_floor: bool = True) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(build_xml(layout, torque, plane, torso_floor))
