"""The options several subcommands share: their arguments (``add_*``, for
the parser) and what they mean (joint lists, sparse models, glTF output,
a Dask scheduler)."""

from __future__ import annotations

from typing import Optional, Tuple

from gplvm_ik import rigs
from gplvm_ik._extras import require
from gplvm_ik.cli.errors import EXIT_MISSED, CommandError
from gplvm_ik.bounds import LIMIT_MARGIN, LIMITS, ROOT_MARGIN, ROOT_MODES, ROOT_PAD_MM
from gplvm_ik.skeleton import Skeleton
from gplvm_ik.units import infer_mm_per_unit


def parse_joints(text: Optional[str]):
    """``--joints``: a preset (upper, arms, full) or a comma list of joint names."""
    if text is None:
        return None
    if "," not in text and text in rigs.PRESETS:
        return text
    names = [n.strip() for n in text.split(",") if n.strip()]
    if len(names) == 1 and names[0] not in rigs.PRESETS and not names[0]:
        raise CommandError("--joints needs a preset (" + ", ".join(rigs.PRESETS) + ") or joint names")
    if len(names) == 1:
        raise CommandError(f"unknown joint preset '{text}'; choose one of: {', '.join(rigs.PRESETS)}, or a comma "
                           "list of two or more joint names")
    return names


def sparse_kind(args, kind: dict) -> dict:
    """ScaledGPLVM keywords for --inducing M / --approximation (none without --inducing)."""
    if args.inducing is None:
        return {}
    if args.inducing < 1:
        raise CommandError(f"--inducing must be a positive number of inducing points; got {args.inducing}")
    if kind.get("back_constraints") or kind.get("dynamics"):
        raise CommandError("--inducing works with the plain model (sgplvm, paper, oracle), lle and hier, not with back "
                           "constraints or dynamics")
    return {"inducing": args.inducing, "approximation": args.approximation}


def length_unit(args, skeleton: Skeleton) -> Tuple[float, str]:
    """(millimetres per file unit, how it was got: "given" or "inferred:
    UNIT"): --mm-per-unit (CommandError unless > 0), else inferred from
    ``skeleton``'s size."""
    if args.mm_per_unit is not None:
        if not args.mm_per_unit > 0:
            raise CommandError(f"--mm-per-unit must be > 0; got {args.mm_per_unit:g}")
        return float(args.mm_per_unit), "given"
    mm, unit = infer_mm_per_unit(skeleton)
    return mm, f"inferred: {unit}"


def gltf_wanted(args) -> bool:
    """--gltf, checked before any work: glTF export needs the gltf extra."""
    if args.gltf:
        require("pygltflib", "gltf", "--gltf")
    return bool(args.gltf)


def dask_client(address: Optional[str]):
    """A dask.distributed Client of --scheduler ADDRESS (None without one)."""
    if not address:
        return None
    return require("distributed", "distributed", "--scheduler").Client(address)


def add_training_arguments(p, latent_dim: bool = True, frames: bool = True,
                           max_train_frames: Optional[int] = None) -> None:
    """How a model is fitted: (with ``latent_dim``) --latent-dim, --max-iters,
    (with ``frames``) --max-train-frames (default ``max_train_frames``, None:
    every frame) and --seed."""
    if latent_dim:
        p.add_argument("--latent-dim", type=int, default=2, metavar="Q",
                       help="the latent space's dimension q (default %(default)s, the paper's)")
    p.add_argument("--max-iters", type=int, default=300, metavar="N",
                   help="training iterations (SCG) at most (default %(default)s)")
    if frames:
        p.add_argument("--max-train-frames", type=int, default=max_train_frames, metavar="M",
                       help="train on at most M frames, evenly spaced over the training files ("
                            + ("default %(default)s" if max_train_frames else "default: every frame") + ")")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of every random choice (training's start, the synthetic catches): the same seed, "
                        "the same model (default %(default)s)")


def add_part_latent_argument(p) -> None:
    """--part-latent-dim Q: each body part's latent dimension (--kind/--method hier)."""
    p.add_argument("--part-latent-dim", type=int, default=None, metavar="Q",
                   help="with hier: each body part's latent dimension q_i (default 2); --latent-dim is the "
                        "root's")


def hierarchical_kind(args, kind: dict, what: str) -> dict:
    """The hierarchical model's keywords from --part-latent-dim (refused for
    another kind of model; ``what`` names the option that chose it)."""
    if args.part_latent_dim is None:
        return {}
    if kind.get("model") != "hierarchical":
        raise CommandError(f"--part-latent-dim applies to the hierarchical model ({what} hier)")
    if args.part_latent_dim < 1:
        raise CommandError(f"--part-latent-dim must be >= 1; got {args.part_latent_dim}")
    return {"part_latent_dim": args.part_latent_dim}


def add_quiet_argument(p) -> None:
    """--quiet: no progress bars."""
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars on stderr (the closing summary still prints)")


def add_model_argument(p, required: bool = True) -> None:
    """--model FILE: a saved model (its skeleton beside it, .skel)."""
    p.add_argument("--model", required=required, metavar="FILE",
                   help="the model file, as gplvm-ik train or select saved it (its skeleton beside it, .skel)"
                        + ("" if required else "; default: none, give --train instead"))


def add_blend_arguments(p, page: bool = False) -> None:
    """--blend-model FILE and --blend S: IK under two models at once (style
    blending); ``page``: the posing page's, whose slider moves S."""
    p.add_argument("--blend-model", metavar="FILE", default=None,
                   help="a second model of the same rig and joints (as gplvm-ik train saved it): IK under both at "
                        "once, their likelihoods weighted (1 - S) and S (style blending"
                        + ("; the page gets a slider for S, labelled with the two files' names; not with --train"
                           if page else "") + "; default: none)")
    p.add_argument("--blend", type=float, default=None, metavar="S",
                   help="with --blend-model: the second model's weight S in [0, 1]"
                        + (" the page starts at" if page else "") + "; 0 gives the first model's "
                        "answer, 1 the second's (default 0.5)")


def add_mm_per_unit_argument(p) -> None:
    """--mm-per-unit F: the files' length unit."""
    p.add_argument("--mm-per-unit", type=float, default=None, metavar="F",
                   help="millimetres per length unit of the files, for errors in mm (default: inferred from the "
                        "skeleton's size, a common unit when one is near, and printed)")


def add_allow_missed_argument(p) -> None:
    """--allow-missed: exit 0 even when a frame missed a hard goal."""
    p.add_argument("--allow-missed", action="store_true",
                   help=f"exit 0 even when a frame missed a hard goal (without it: exit {EXIT_MISSED}, every file "
                        "written); the summary and the per-frame status are written either way")


def add_fps_argument(p, what: str = "resample every BVH file read to HZ frames per second, and say so") -> None:
    """--fps HZ: resample the files read (default: each at its own rate)."""
    p.add_argument("--fps", type=float, default=None, metavar="HZ",
                   help=f"{what} (default: none, each file at its own rate, its Frame Time)")


def add_sparse_arguments(p) -> None:
    """--inducing M and --approximation: a sparse model."""
    p.add_argument("--inducing", type=int, default=None, metavar="M",
                   help="a sparse model with M inducing points, for tens of thousands of frames (default: none, "
                        "a dense model)")
    p.add_argument("--approximation", default="vfe", choices=["vfe", "dtc", "fitc"],
                   help="the sparse likelihood with --inducing (default %(default)s)")


def add_goal_arguments(p, orientation: bool = True, saved_model: bool = False) -> None:
    """--effectors, --joints and (with ``orientation``) --orientation: the
    goals and the modelled joints (with ``saved_model``, a model's own by default)."""
    p.add_argument("--effectors", metavar="A,B,...", default=None,
                   help="the goals' effectors, comma-separated (default right_hand; for train: the skeleton's "
                        "effectors, default every common one it models): right_hand, left_hand, head, right_foot, "
                        "left_foot, pelvis, or a joint's name")
    if saved_model:
        p.add_argument("--joints", metavar="PRESET", default=None,
                       help="the modelled joints (default: the model's, as given at train; a model file from before "
                            "models kept them needs them again): upper, arms, full or comma-separated joint names")
    else:
        p.add_argument("--joints", metavar="PRESET", default=None,
                       help="the modelled joints: upper (default: torso, head, right arm), arms (both arms), full "
                            "(arms and legs), or comma-separated joint names")
    if orientation:
        p.add_argument("--orientation", metavar="A,...", default=None,
                       help="effectors whose world orientation is a goal too, e.g. head: a headset's rotation "
                            "(default: none)")


def add_plant_arguments(p, source: str = "the source BVH", note: str = "") -> None:
    """--plant and --plant-from: effectors (feet) held where they stand, as hard goals of their own."""
    p.add_argument("--plant", metavar="A,...", default=None,
                   help="effectors to keep where they stand, comma-separated, e.g. left_foot,right_foot: hard "
                        "goals of their own while the other goals move (the skeleton's effectors, as "
                        "--effectors names them; default: none)")
    p.add_argument("--plant-from", default=None, choices=["first", "source"],
                   help="with --plant: where they stay: where the first frame has them (first, the default), or "
                        f"where {source} has them in each frame (source){note}")


def add_gltf_argument(p, what: str) -> None:
    """--gltf: also write ``what`` as glTF."""
    p.add_argument("--gltf", action="store_true",
                   help=f"{what}, in metres (needs the gltf extra: pip install 'gplvm_ik[gltf]')")


def add_velocity_argument(p, rule: bool = True) -> None:
    """--velocities: velocity columns (with ``rule``: and the IK's rule for them)."""
    if rule:
        p.add_argument("--velocities", nargs="?", const="free", default=None, choices=["free", "fixed"],
                       help="append each pose entry's velocity (its rate per second, by finite differences at the "
                            "clip's frame rate) to the features; IK leaves them to the model (free, the default) or "
                            "fixes them from the previous frame along a path (fixed)")
    else:
        p.add_argument("--velocities", action="store_true",
                       help="append each pose entry's velocity (its rate per second, by finite differences at the "
                            "clip's frame rate) to the features")


def add_velocity_rule_argument(p) -> None:
    """--velocity-rule: the IK's rule for a model's velocity columns."""
    p.add_argument("--velocity-rule", default=None, choices=["free", "fixed"],
                   help="for a model with velocity columns: leave them to the model or fix them from the previous "
                        "frame along a path (default: the rule gplvm-ik select scored the model with, in its "
                        ".selection.json, else free)")


def add_bound_arguments(p) -> None:
    """--root, --root-margin, --root-pad-mm, --limits, --limit-margin: bounds from the data (gplvm_ik.bounds)."""
    p.add_argument("--root", default="free", choices=ROOT_MODES,
                   help="where the root (the hips: translation and rotation) may go: free as any joint, bounded "
                        "within its range in the training poses widened by --root-margin and --root-pad-mm, or "
                        "fixed at the start pose's (default %(default)s)")
    p.add_argument("--root-margin", type=float, default=ROOT_MARGIN, metavar="F",
                   help="with --root bounded: widen each root entry's training range by F of itself on each side "
                        "(default %(default)s)")
    p.add_argument("--root-pad-mm", type=float, default=ROOT_PAD_MM, metavar="MM",
                   help="with --root bounded: and the root's translation by MM millimetres more on each side "
                        "(default %(default)s)")
    p.add_argument("--limits", default="off", choices=LIMITS,
                   help="joint limits: data keeps each modelled joint's rotation (its quaternion's entries) within "
                        "its range in the training poses widened by --limit-margin; off, none but the search's own "
                        "(default %(default)s)")
    p.add_argument("--limit-margin", type=float, default=LIMIT_MARGIN, metavar="F",
                   help="with --limits data: widen each joint's training range by F of itself on each side "
                        "(default %(default)s)")


def bound_options(args) -> dict:
    """Every solver's bound keywords (root, limits, root_margin, root_pad_mm,
    limit_margin, mm_per_unit: --mm-per-unit, else inferred per skeleton)
    from the options; CommandError for a margin or pad that is not finite
    and >= 0."""
    for flag, value in (("--root-margin", args.root_margin), ("--root-pad-mm", args.root_pad_mm),
                        ("--limit-margin", args.limit_margin)):
        if not (value >= 0 and value != float("inf")):
            raise CommandError(f"{flag} must be finite and >= 0; got {value:g}")
    return {"root": args.root, "limits": args.limits, "root_margin": float(args.root_margin),
            "root_pad_mm": float(args.root_pad_mm), "limit_margin": float(args.limit_margin),
            "mm_per_unit": getattr(args, "mm_per_unit", None)}


def add_restarts_argument(p) -> None:
    """--restarts N: the IK's restarts per frame."""
    p.add_argument("--restarts", type=int, default=None, metavar="N",
                   help="IK restarts per frame (default: what gplvm-ik select chose for the model, in its "
                        ".selection.json, else 2; 0 is the paper's method)")
