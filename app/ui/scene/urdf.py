"""A URDF robot's link frames and meshes, built with viser's public scene API.

The URDF is read with yourdfpy (its visual scene graph gives each link's meshes and their
placement). Under a root node there is one frame per joint, at the joint's child link and
nested like the kinematic tree, and each link's meshes inside its frame; moving a joint is
then one frame update (``robot.py`` does it). This is the layout of
``viser.extras.ViserUrdf``, built here so that the frames are ours to pose.

``package://`` mesh paths are resolved against the element's ``package_root`` first, then
next to the URDF, so robots from example-robot-data and from the project's own files both
load. Translucent robots (ghosts) get one flat tint instead of the URDF's materials, and may
be drawn a little inflated (``scale``): a ghost exactly on top of the solid robot (both start
from the same pose) would otherwise z-fight with it, striping the shared surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import trimesh
import viser

if TYPE_CHECKING:
    import yourdfpy

Tint = tuple[int, int, int, float]  # RGB and opacity


def resolve_mesh(fname: str, urdf_dir: Path, package_root: Path | None) -> str:
    """A mesh file name from a URDF as an existing path when one can be found."""
    if fname.startswith("package://"):
        rest = fname[len("package://"):]
        tail = rest.split("/", 1)[1] if "/" in rest else rest
        roots = [package_root] if package_root is not None else []
        for root in [*roots, urdf_dir, urdf_dir.parent]:
            for candidate in (root / rest, root / tail):
                if candidate.exists():
                    return str(candidate)
    import yourdfpy

    return yourdfpy.filename_handler_magic(fname, dir=str(urdf_dir))


def load_urdf(path: Path, package_root: Path | None) -> yourdfpy.URDF:
    import yourdfpy

    path = Path(path)
    return yourdfpy.URDF.load(
        path, build_scene_graph=True, load_meshes=True, build_collision_scene_graph=False,
        load_collision_meshes=False,
        filename_handler=partial(resolve_mesh, urdf_dir=path.parent, package_root=package_root),
    )


def node_name(scene: trimesh.Scene, frame: str, root: str) -> str:
    """The viser node of a URDF frame: its chain of parent links below ``root``, so that
    viser nests the nodes as the kinematic tree (``root/link1/link2/...``)."""
    parts = []
    while frame != scene.graph.base_frame:
        parts.append(frame)
        frame = scene.graph.transforms.parents[frame]
    return "/".join([root, *reversed(parts)])


@dataclass
class UrdfNodes:
    """The viser nodes of one robot: a frame per joint (in ``urdf.joint_map`` order, each at
    the joint's child link) and every visual mesh."""

    frames: list[viser.FrameHandle]
    meshes: list[viser.MeshHandle | viser.GlbHandle]


def add_urdf(api: viser.SceneApi, urdf: yourdfpy.URDF, root: str,
             tint: Tint | None = None, scale: float = 1.0) -> UrdfNodes:
    """Add the robot's frames and meshes under node ``root`` (which the caller owns); a
    tinted robot's meshes are scaled by ``scale`` about their link frames."""
    scene = urdf.scene
    visual = f"{root}/visual"
    api.add_frame(visual, show_axes=False)
    frames = [api.add_frame(node_name(scene, j.child, visual), show_axes=False)
              for j in urdf.joint_map.values()]
    meshes = []
    for geom, mesh in scene.geometry.items():
        placed = mesh.copy()  # apply_transform: the graph may hold scale or reflection too
        placed.apply_transform(urdf.get_transform(geom, scene.graph.transforms.parents[geom]))
        meshes.append(_add_mesh(api, node_name(scene, geom, visual), placed, tint, scale))
    return UrdfNodes(frames, meshes)


def _add_mesh(api: viser.SceneApi, name: str, mesh: trimesh.Trimesh,
              tint: Tint | None, scale: float = 1.0) -> viser.MeshHandle | viser.GlbHandle:
    if tint is None:
        return api.add_mesh_trimesh(name, mesh)
    return api.add_mesh_simple(name, mesh.vertices, mesh.faces, color=tint[:3],
                               opacity=tint[3], scale=scale)
