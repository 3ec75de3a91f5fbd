"""Several objects in one model structure, so a batched simulator compiles once for all of them.

The padded scene's object body carries the collision hulls of every object, or (``mesh_slots``)
as many hull geoms as one object has at most, each world pointing them at its object's meshes.
One object's trial differs from another's only in values: the hulls it does not use are absent
(a NaN bounding radius, which the plane and sphere tests of MuJoCo Warp's all-pairs broadphase
reject, so they never reach the narrowphase; Warp picks that broadphase below 250k geom pairs,
far above any padded scene here), the hulls' friction and contact softness may be jittered, and
the body has that object's mass properties with what MuJoCo derives from them. MuJoCo Warp
takes these values as per-world model arrays, so trials of different objects (and with jittered
masses, frictions or softness) share one batch and one compilation; C MuJoCo keeps simulating
each object's own scene."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjcf.cell import CellConfig
from mjcf.objects import ObjectAsset
from mjcf.scene import OBJECT, build_scene, hull_mesh

# Per-world fields besides the hulls' radius and friction: the mass properties (whole arrays:
# the object's body and dofs differ; mj_setConst derives the last three from the first four).
MASS_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_iquat",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
)


class PaddingError(ValueError):
    """A model is not one of the padded scene's objects; build the scene with that object."""


# Per-world fields of a hull geom that takes another object's mesh (``mesh_slots``): the mesh,
# and what the compiler derives from it (the geom's frame on the body, its bounds).
SLOT_FIELDS = ("geom_dataid", "geom_size", "geom_aabb", "geom_pos", "geom_quat")


@dataclass(frozen=True)
class PaddedScene:
    """One model for the objects ``names``; ``values`` gives an object's per-world fields.

    With ``mesh_slots``, the object body has only as many hull geoms as the most hulls of one
    object, and each world points them at its object's hull meshes (MuJoCo Warp takes a mesh
    id per world): the broadphase then tests as many object geoms as one object has, however
    many objects the structure holds. Without, it carries every object's hulls (the only way
    MJX's JAX path can take them), and tests them all.
    """

    model: mujoco.MjModel
    names: tuple[str, ...]
    hulls: tuple[int, ...]  # hull count of each object
    mesh_slots: bool = False
    _owners: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # A structure may pad a thousand objects, and every trial's values look its object up
        # (a name given twice: its first place, as names.index gave).
        owners: dict[str, int] = {}
        for n, name in enumerate(self.names):
            owners.setdefault(name, n)
        object.__setattr__(self, "_owners", owners)

    def hull_geoms(self, name: str) -> np.ndarray:
        """Geom ids of the hulls of object ``name``."""
        owner = self._owner(name)
        names = (hull_mesh(i, 0 if self.mesh_slots else owner) for i in range(self.hulls[owner]))
        return np.array([self.model.geom(geom).id for geom in names])

    def values(self, name: str, own: mujoco.MjModel) -> dict[str, np.ndarray]:
        """Per-world fields that make the padded model simulate object ``name``.

        Args:
            name: one of ``names``.
            own: that object's own scene model (or a copy with its mass or friction changed):
                the source of every value, so the padded trial is the trial of ``own``.

        Raises:
            PaddingError: ``name`` is not padded here, or ``own`` has other bodies, dofs or
                hulls.
        """
        mine = self.hull_geoms(name)
        try:
            theirs = np.array([own.geom(hull_mesh(i)).id for i in range(len(mine))])
        except KeyError as exc:
            raise PaddingError(
                f"{name}: its model has fewer hulls than it was padded with"
            ) from exc
        if own.nbody != self.model.nbody or own.nv != self.model.nv:
            raise PaddingError(f"{name}: its model's bodies or dofs differ from the padded scene")
        meshes = self._meshes(name)
        if not all(
            _same_mesh(own, own.geom_dataid[g], self.model, m)
            for g, m in zip(theirs, meshes, strict=True)
        ):
            raise PaddingError(f"{name}: its hulls differ from those the scene was padded with")
        values = {key: getattr(own, key).copy() for key in MASS_FIELDS}
        body = self.model.geom_bodyid == self.model.body(OBJECT).id
        values["geom_rbound"] = self.model.geom_rbound.copy()
        values["geom_rbound"][body & (self.model.geom_contype > 0)] = np.nan
        geom_fields = ("geom_friction", "geom_solref", *(SLOT_FIELDS if self.mesh_slots else ()))
        values |= {key: getattr(self.model, key).copy() for key in geom_fields}
        for key in ("geom_rbound", *geom_fields):
            values[key][mine] = getattr(own, key)[theirs]
        if self.mesh_slots:
            values["geom_dataid"][mine] = meshes
        return values

    def _meshes(self, name: str) -> np.ndarray:
        """Mesh ids of the hulls of object ``name`` in the padded model."""
        owner = self._owner(name)
        return np.array([self.model.mesh(hull_mesh(i, owner)).id for i in range(self.hulls[owner])])

    def _owner(self, name: str) -> int:
        if name not in self._owners:
            raise PaddingError(f"{name!r} is not one of the padded objects {list(self.names)}")
        return self._owners[name]


def _same_mesh(a: mujoco.MjModel, mesh_a: int, b: mujoco.MjModel, mesh_b: int) -> bool:
    """Whether mesh ``mesh_a`` of ``a`` compiled to the vertices of mesh ``mesh_b`` of ``b``
    (bit for bit: the same vertices compile alike in any scene)."""
    if a.mesh_vertnum[mesh_a] != b.mesh_vertnum[mesh_b]:
        return False
    first_a, first_b, n = a.mesh_vertadr[mesh_a], b.mesh_vertadr[mesh_b], a.mesh_vertnum[mesh_a]
    return np.array_equal(a.mesh_vert[first_a : first_a + n], b.mesh_vert[first_b : first_b + n])


def pad_scenes(
    assets: Sequence[ObjectAsset],
    gripper: str = "ezgripper",
    cell: CellConfig | None = None,
    mesh_slots: bool = False,
) -> PaddedScene:
    """The padded scene of ``assets`` (their own scenes built with the same gripper and cell);
    see ``PaddedScene`` for ``mesh_slots``."""
    built = build_scene(assets[0], gripper, cell, tuple(assets[1:]), mesh_slots)
    names, hulls = tuple(a.name for a in assets), tuple(len(a.hulls) for a in assets)
    return PaddedScene(built.model, names, hulls, mesh_slots)


@dataclass(frozen=True)
class PaddedScenes:
    """Objects padded in groups, one model structure a group: a structure's cost per step grows
    with the hulls it carries, so a dataset is split into structures of a bounded size."""

    scenes: tuple[PaddedScene, ...]
    _numbers: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        numbers = {name: n for n, padded in enumerate(self.scenes) for name in padded.names}
        object.__setattr__(self, "_numbers", numbers)

    def index(self, name: str) -> int:
        """The number of the structure that pads object ``name``.

        Raises:
            PaddingError: no structure pads it.
        """
        if name not in self._numbers:
            raise PaddingError(f"{name!r} is not one of the padded objects")
        return self._numbers[name]

    def of(self, name: str) -> PaddedScene:
        """The structure that pads object ``name``."""
        return self.scenes[self.index(name)]

    @property
    def sizes(self) -> tuple[int, ...]:
        """The number of objects each structure pads."""
        return tuple(len(padded.names) for padded in self.scenes)


def pad_in_groups(
    assets: Sequence[ObjectAsset],
    per_structure: int,
    gripper: str = "ezgripper",
    cell: CellConfig | None = None,
    mesh_slots: bool = False,
) -> PaddedScenes:
    """``assets`` in order, padded into as few structures of at most ``per_structure`` objects
    as hold them, of sizes that differ by one at most (``mesh_slots``: see ``PaddedScene``)."""
    count = -(-len(assets) // per_structure)
    cuts = np.linspace(0, len(assets), count + 1).round().astype(int)
    groups = [assets[a:b] for a, b in itertools.pairwise(cuts)]
    return PaddedScenes(tuple(pad_scenes(group, gripper, cell, mesh_slots) for group in groups))
