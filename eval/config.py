"""The run configuration: every field is a ``graspeval run`` flag (and, later, a config key)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import graspgen
from eval.configargs import check_value, field_types
from eval.errors import ConfigValueError, RunConfigError
from mjcf import BUILTIN_NAMES, COACD_TIMEOUT, LONGEST_TIMEOUT
from mjcf.cell import CellConfig

if TYPE_CHECKING:
    from mjcf.grippers import GripperInfo

_WORKSPACE = CellConfig().workspace
# Objects padded into one model structure under MuJoCo Warp where every object's hulls are on
# the body (warp_staged; the native mode's mesh slots take all objects in one structure: 1,000
# still 0.76x five objects' rate in bench_padded.py, H200 2026-12-22). The issue's rule: as
# many as keep the step rate >= 80 % of five objects'. bench_padded.py on an H200 (8,192 worlds, 512
# steps, 2026-12-21): 25 objects 0.891x the five objects' 6.34M steps/s, 100 0.692x, 250 0.489x;
# 25 is the largest size measured within the rule (on this VM's CPU, 64 worlds, 50 was 0.79x).
OBJECTS_PER_STRUCTURE = 25
# ... unless the objects have so few trials each that such structures hold fewer than
# STRUCTURE_TRIALS: a structure's pool is then narrow, and a narrow pool's step costs nearly
# what a wide one's does (on an H200 about 1.3 ms + 0.32 us a world), so many narrow pools
# stepping in turn leave the GPU waiting. pybullet:all --poses 1 --reps 2 (4 trials an object):
# 40 structures of 25 objects, 388 s on an H200; 4 of 250, 126 s on an H100 (2026-12-21). Up to
# MOST_OBJECTS_PER_STRUCTURE, the largest size measured (0.49x the five objects' step rate).
STRUCTURE_TRIALS = 4096
MOST_OBJECTS_PER_STRUCTURE = 250
# A planner call's time limit: generous beside the built-ins (tens of milliseconds a view here)
# and a learned planner's forward pass on a CPU (seconds), short beside a run's hours.
PLAN_TIMEOUT_SECONDS = 120.0


# Fields that say where and how a run executes, not what it measures: a sweep's identity leaves
# them out, and neither a sweep nor a study varies them (nor the backend).
MACHINE_FIELDS = (
    "out",
    "workers",
    "ray",
    "mjx_chunk",
    "mjx_contacts",
    "mjx_graph_mode",
    "mjx_streams",
    "mjx_pool",
    "mjx_objects_per_structure",
    "decompose_timeout",
    "plan_timeout",
)

# Fields that set which trials a run has: swept, trial N of one point is another object, pose or
# draw at the next, so points are not paired by trial; a study, scoring each of its trials on
# the same trials, does not tune them.
TRIAL_FIELDS = ("objects", "poses", "reps", "seed")


def identity(fields: dict) -> dict:
    """A run's fields (``dataclasses.asdict`` of its config, or a manifest's ``config``) less
    ``MACHINE_FIELDS``, as JSON values: what its trials are."""
    return json.loads(json.dumps({k: v for k, v in fields.items() if k not in MACHINE_FIELDS}))


def changed_fields(a: dict, b: dict) -> list[str]:
    """The fields two runs' identities (``identity``) hold different values of, sorted."""
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def _help(text: str, *flags: str) -> dict:
    return {"help": text, "flags": flags}


_GRASP_FIELDS = {f.name: f for f in dataclasses.fields(graspgen.GraspConfig)}
# The planner's own parameters a run sets as they are (GraspConfig's defaults and help); the
# gripper sets finger_length and max_opening, the run h, the crop box and the rules, each trial
# the seed, the cell the robot's position.
PLANNER_FIELDS = (
    "plane_threshold", "ransac_iterations", "min_plane_fraction", "cluster_tolerance",
    "min_object_points", "voxel_size", "top_percentile", "min_fingertip_height",
    "upright_angle_deg", "upright_ratio", "round_ratio",
)  # fmt: skip


def _planner_field(name: str):
    """A run field that is the planner parameter ``name`` (``graspgen.GraspConfig``'s)."""
    source = _GRASP_FIELDS[name]
    return field(default=source.default, metadata=_help(f"planner: {source.metadata['help']}"))


@dataclass(frozen=True)
class Uncertainty:
    """What is not known exactly about the physics, drawn anew for every trial (half-ranges of
    uniform draws; 0 draws nothing). The values come from the run's fields; see
    ``RunConfig`` for their documented ranges.

    Attributes:
        mass: relative half-range of the object's mass factor.
        friction: relative half-range of the object's friction factor.
        friction_scale: the run's factor on every object's friction, times the draw.
        hold: half-range of the holding torque's share added to the gripper's (clipped to 0-1).
        camera_mm: half-range of the camera's position error on each axis (mm).
        camera_deg: half-range of its orientation error about each axis (deg).
        softness: relative half-range of the factor on the object's contact time constant.
    """

    mass: float = 0.0
    friction: float = 0.0
    friction_scale: float = 1.0
    hold: float = 0.0
    camera_mm: float = 0.0
    camera_deg: float = 0.0
    softness: float = 0.0


@dataclass(frozen=True)
class RunConfig:
    """What to evaluate and how: objects, trials, methods, backend, and the planner's knobs."""

    objects: tuple[str, ...] = field(
        default=BUILTIN_NAMES,
        metadata=_help(
            "objects: built-in names, mesh or URDF paths, folders or globs of them, object-spec "
            "files (.toml/.csv: path or name, scale, mass, friction, reflectivity each), "
            "pybullet:N (N of the pybullet wheel's 1,000, drawn by --seed) or pybullet:all; "
            "ITEM#scale=S,mass=M for an object's own values (a set's: each of its objects')"
        ),
    )
    scale: float | None = field(
        default=None,
        metadata=_help("factor on every object's size (a mesh in mm: 0.001); none: metres as is"),
    )
    mass: float | None = field(
        default=None,
        metadata=_help(
            "every object's mass (kg); none: the built-in's, the URDF's or volume x density"
        ),
    )
    poses: int = field(default=3, metadata=_help("resting poses per object (the paper: 3)"))
    reps: int = field(default=5, metadata=_help("repetitions per pose (the paper: 5)"))
    methods: tuple[str, ...] = field(
        default=("denoun", "suzuki"),
        metadata=_help(
            "planners to compare: built-in (denoun, suzuki), installed plug-ins (graspeval "
            "planners lists them) or package.module:function"
        ),
    )
    backend: Literal["cpu", "mjx"] = field(default="cpu", metadata=_help("physics backend"))
    mjx_impl: Literal["auto", "jax", "warp"] = field(
        default="auto",
        metadata=_help(
            "mjx implementation; auto: warp on a GPU with warp-lang installed, else jax"
        ),
    )
    mjx_chunk: int = field(
        default=4096, metadata=_help("mjx: trials stepped together (sized to device memory)")
    )
    mjx_contacts: int = field(
        default=64,
        metadata=_help("mjx warp: contacts allocated per trial (doubled on an overflow)"),
    )
    mjx_graph_mode: Literal["auto", "warp", "warp_staged", "warp_staged_ex", "none", "native"] = (
        field(
            default="auto",
            metadata=_help(
                "mjx warp: how steps run on the GPU; native: MuJoCo Warp without JAX, a "
                "chunk's step captured once as a CUDA graph (one GPU); warp_staged, "
                "warp_staged_ex, warp, none: MJX's CUDA graph modes under JAX (plain warp "
                "re-captures every step of a scan); auto: native on one GPU, warp_staged on "
                "several, MJX's own choice on a CPU"
            ),
        )
    )
    mjx_streams: int = field(
        default=4,
        metadata=_help(
            "mjx native: chunks stepped side by side on the GPU, each on its own CUDA stream "
            "(a chunk starts as soon as it fills)"
        ),
    )
    mjx_pool: int | None = field(
        default=None,
        metadata=_help(
            "mjx native: the widest pool of worlds the trials stream into, each world taking "
            "the next trial when its own ends; 0: chunks side by side (--mjx-streams); none: "
            "16384 worlds on a GPU, chunks on a CPU"
        ),
    )
    mjx_objects_per_structure: int | None = field(
        default=None,
        metadata=_help(
            "mjx warp: most objects padded into one model structure (one compilation, one "
            "pool of worlds each); none: all in one in the native graph mode (each world "
            "points a few hull geoms at its object's meshes), else "
            f"{OBJECTS_PER_STRUCTURE} (a structure's step slows with the hulls it carries), or "
            f"as many as hold {STRUCTURE_TRIALS} trials (at most {MOST_OBJECTS_PER_STRUCTURE}) "
            "where the objects have few trials each"
        ),
    )
    seed: int = field(default=0, metadata=_help("seed of every random draw of the run"))
    out: str | None = field(
        default=None,
        metadata=_help(
            "output folder (a run stopped part way resumes there when run again); none: "
            "runs/<timestamp>"
        ),
    )
    workers: int = field(
        default=0,
        metadata=_help("processes for render, plan and IK; cpu simulation threads (0: every core)"),
    )
    decompose_timeout: float = field(
        default=COACD_TIMEOUT,
        metadata=_help("seconds CoACD may take on one object before it is left out"),
    )
    plan_timeout: float = field(
        default=PLAN_TIMEOUT_SECONDS,
        metadata=_help(
            "seconds one planner call may take before its trial is recorded as no_grasp with "
            "planner_error (0: no limit)"
        ),
    )
    ray: str | None = field(
        default=None,
        metadata=_help("run shards on Ray: 'local' (a cluster here), 'auto' or an address"),
    )
    gripper: Literal["ezgripper", "parallel"] = field(
        default="ezgripper", metadata=_help("gripper model")
    )
    noise: Literal["kinect_v2", "simple", "none"] = field(
        default="kinect_v2",
        metadata=_help(
            "depth noise: kinect_v2 (Fankhauser et al. 2015 with flying pixels and drop-outs, "
            "eval/trial/noise.py), simple (the old axial-only placeholder) or none"
        ),
    )
    camera_jitter: tuple[float, float] = field(
        default=(0.0, 0.0),
        metadata=_help(
            "MM,DEG: per-trial camera pose error, position (mm, each axis) and rotation (deg, "
            "each axis), drawn uniformly within +-"
        ),
    )
    h: float = field(
        default=0.25,
        metadata=_help("pregrasp distance h from the object centre (m)", "--pregrasp-distance"),
    )
    crop_x_min: float = field(default=_WORKSPACE[0][0], metadata=_help("crop box x min (m)"))
    crop_x_max: float = field(default=_WORKSPACE[1][0], metadata=_help("crop box x max (m)"))
    crop_y_min: float = field(default=_WORKSPACE[0][1], metadata=_help("crop box y min (m)"))
    crop_y_max: float = field(default=_WORKSPACE[1][1], metadata=_help("crop box y max (m)"))
    crop_z_min: float = field(default=_WORKSPACE[0][2], metadata=_help("crop box z min (m)"))
    crop_z_max: float = field(default=_WORKSPACE[1][2], metadata=_help("crop box z max (m)"))
    axis_rule: Literal["results", "literal"] = field(
        default="results", metadata=_help("denoun's upright/lying reading (DESIGN §2)")
    )
    centroid_correction: bool = field(
        default=True, metadata=_help("denoun's plane-height correction of the centroid")
    )
    plane_threshold: float = _planner_field("plane_threshold")
    ransac_iterations: int = _planner_field("ransac_iterations")
    min_plane_fraction: float = _planner_field("min_plane_fraction")
    cluster_tolerance: float = _planner_field("cluster_tolerance")
    min_object_points: int = _planner_field("min_object_points")
    voxel_size: float | None = _planner_field("voxel_size")
    top_percentile: float = _planner_field("top_percentile")
    min_fingertip_height: float = _planner_field("min_fingertip_height")
    upright_angle_deg: float = _planner_field("upright_angle_deg")
    upright_ratio: float = _planner_field("upright_ratio")
    round_ratio: float = _planner_field("round_ratio")
    tool_point: Literal["default", "palm", "eg_manipulator", "pad_centre", "fingertips"] = field(
        default="default",
        metadata=_help(
            "the gripper frame placed at the grasp position centroid + h u (eval/trial/tool.py); "
            "default: the gripper's own reading (EZGripper: eg_manipulator)"
        ),
    )
    close_effort: float = field(
        default=1.0,
        metadata=_help(
            "EZGripper: share of the servo's TORQUE_MAX while closing; it sets the fingers' "
            "speed too (libezgripper: 100 its GUI's hard close, 50 its example, 10 its soft "
            "close); the parallel jaw needs 1"
        ),
    )
    hold_force: float | None = field(
        default=None,
        metadata=_help(
            "share of the servo's TORQUE_MAX kept once the gripper has closed (at most "
            "close_effort); none: the gripper's own (EZGripper: 0.13, the maker's TORQUE_HOLD; "
            "the lab's driver sets 0)"
        ),
    )
    friction: float = field(
        default=0.5,
        metadata=_help("sliding friction of mesh objects (built-ins carry their material's)"),
    )
    friction_scale: float = field(
        default=1.0, metadata=_help("factor on every object's friction coefficient")
    )
    mass_jitter: float = field(default=0.0, metadata=_help("relative object mass jitter (±)"))
    friction_jitter: float = field(
        default=0.0, metadata=_help("relative object friction jitter (±)")
    )
    softness_jitter: float = field(
        default=0.0,
        metadata=_help(
            "relative ± on the time constant of the object's contacts (MuJoCo's solref, 0.02 s) "
            "per trial: how far the pads and the surface give, not measured for these items"
        ),
    )
    hold_jitter: float = field(
        default=0.0,
        metadata=_help(
            "± added to the holding share of the closing torque per trial (clipped to 0-1): "
            "between the lab's 0 and the maker's 0.13 is +-0.07 around 0.065"
        ),
    )

    def __post_init__(self) -> None:
        hints = field_types(RunConfig)
        for name in (f.name for f in dataclasses.fields(self)):
            try:
                object.__setattr__(self, name, check_value(getattr(self, name), hints[name], name))
            except ConfigValueError as exc:  # a Python caller's value: the API's error
                raise RunConfigError(str(exc)) from exc
        if not self.objects:
            raise RunConfigError("objects: name at least one object")
        if self.seed < 0:  # before the objects: a pybullet:N sample is drawn by it
            raise RunConfigError(f"seed must be 0 or more, got {self.seed}")
        from mjcf.library import run_objects  # meshes: imported once a run is set

        object.__setattr__(self, "objects", run_objects(self.objects, self.seed))
        for name in ("scale", "mass"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise RunConfigError(f"{name} must be positive or none, got {value}")
        if not self.methods:
            raise RunConfigError(
                "methods: name at least one planner (graspeval planners lists them)"
            )
        if len(set(self.methods)) < len(self.methods):
            raise RunConfigError(f"methods: name each planner once, got {self.methods}")
        for method in self.methods:
            try:
                graspgen.resolve(method)  # imported here: a bad name fails before any work
            except graspgen.UnknownPlannerError as exc:
                raise RunConfigError(f"methods: {exc}") from exc
        for name in ("poses", "reps"):
            if getattr(self, name) < 1:
                raise RunConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        if min(self.mjx_chunk, self.mjx_contacts, self.mjx_streams) < 1:
            raise RunConfigError("mjx_chunk, mjx_contacts and mjx_streams must be at least 1")
        if self.mjx_pool is not None and self.mjx_pool < 0:
            raise RunConfigError(f"mjx_pool must be 0 (no pool) or more, got {self.mjx_pool}")
        if self.mjx_objects_per_structure is not None and self.mjx_objects_per_structure < 1:
            raise RunConfigError(
                "mjx_objects_per_structure must be at least 1, got "
                f"{self.mjx_objects_per_structure}"
            )
        if self.workers < 0:
            raise RunConfigError(f"workers must be 0 (every core) or more, got {self.workers}")
        if not self.h > 0:
            raise RunConfigError(f"h must be positive, got {self.h}")
        if not 0 < self.decompose_timeout <= LONGEST_TIMEOUT:
            raise RunConfigError(
                f"decompose_timeout must be positive seconds up to {LONGEST_TIMEOUT:g} (a day), "
                f"got {self.decompose_timeout}"
            )
        if not 0 <= self.plan_timeout <= LONGEST_TIMEOUT:
            raise RunConfigError(
                f"plan_timeout must be 0 (no limit) or positive seconds up to "
                f"{LONGEST_TIMEOUT:g} (a day), got {self.plan_timeout}"
            )
        if not (self.friction_scale > 0 and self.friction > 0):
            raise RunConfigError(
                f"friction and friction_scale must be positive, got {self.friction} and "
                f"{self.friction_scale}"
            )
        if not 0 < self.close_effort <= 1:
            raise RunConfigError(f"close_effort must be in (0, 1], got {self.close_effort}")
        if self.hold_force is not None and not 0 <= self.hold_force <= 1:
            raise RunConfigError(f"hold_force must be in [0, 1] or none, got {self.hold_force}")
        if min(self.camera_jitter) < 0:  # two numbers: the type check saw to it
            raise RunConfigError(
                f"camera_jitter must be two non-negative numbers MM,DEG, got {self.camera_jitter}"
            )
        for name in ("mass_jitter", "friction_jitter", "softness_jitter"):  # a share of ±
            if not 0 <= getattr(self, name) < 1:
                raise RunConfigError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if not 0 <= self.hold_jitter <= 1:
            raise RunConfigError(f"hold_jitter must be in [0, 1], got {self.hold_jitter}")
        jitter = self.mass_jitter or self.friction_jitter or self.softness_jitter
        if self.backend == "mjx" and self.mjx_impl == "jax" and jitter:  # per-world: warp only
            raise RunConfigError(
                "mass, friction and softness jitter run on the cpu backend or on --mjx-impl warp"
            )

    def identity(self) -> dict:
        """What the run measures, as JSON values: every field but ``MACHINE_FIELDS`` (two runs
        with the same identity ran the same trials, wherever they ran)."""
        return identity(dataclasses.asdict(self))

    def uncertainty(self) -> Uncertainty:
        """The per-trial physical draws of this run."""
        return Uncertainty(
            mass=self.mass_jitter,
            friction=self.friction_jitter,
            friction_scale=self.friction_scale,
            hold=self.hold_jitter,
            camera_mm=self.camera_jitter[0],
            camera_deg=self.camera_jitter[1],
            softness=self.softness_jitter,
        )

    def check_planner_fields(self) -> None:
        """Refuses bad planner and gripper parameters (crop box, rules, h against the
        gripper's finger length, the tool point) before any work.

        Raises:
            GraspError, ObjectError: the parameter at fault named.
        """
        from mjcf.grippers import gripper_info

        gripper = gripper_info(self.gripper)
        self.grasp_config(gripper)
        gripper.tool_site(self.tool_point)

    def _crop(self):
        return (
            (self.crop_x_min, self.crop_y_min, self.crop_z_min),
            (self.crop_x_max, self.crop_y_max, self.crop_z_max),
        )

    def grasp_config(self, gripper: GripperInfo) -> graspgen.GraspConfig:
        """The planner's parameters for this run on ``gripper`` (checked by GraspConfig)."""
        return graspgen.GraspConfig(
            crop=self._crop(),
            finger_length=gripper.finger_length,
            max_opening=gripper.max_opening,
            pregrasp_distance=self.h,
            axis_rule=self.axis_rule,
            centroid_correction=self.centroid_correction,
            **{name: getattr(self, name) for name in PLANNER_FIELDS},
        )
