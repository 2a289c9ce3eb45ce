"""The ``vdanim`` command line: the parser (one subcommand per stage of the paper),
:func:`main`, and how errors become exit codes and one-line messages. The commands themselves
are in :mod:`vdanim.cli.commands`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

from vdanim import __version__, interrupt
from vdanim.cli.base import (
    DEFAULT_MAX_RMS,
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_MISSING_DEPENDENCY,
    EXIT_NOT_AVAILABLE,
    EXIT_TERMINATED,
    NotAvailableError,
    Output,
)
from vdanim.errors import MissingDependencyError, VdanimError
from vdanim.render.gl import RenderBackendError

__all__ = ["main", "build_parser", "size_arg", "view_arg", "exit_code"]

#: the camera models a sketch may ask for and the named views — vdanim.camera.MODELS and
#: VIEWS, written out so that the parser loads no numpy (a test keeps them equal)
SKETCH_CAMERA_MODELS = ("auto", "perspective", "projective", "affine", "weak_perspective",
                        "orthographic")
VIEW_NAMES = ("front", "back", "left", "right", "top", "bottom")


def view_arg(text: str) -> str | tuple[float, float, float]:
    """A view hint: a named view, or a viewpoint ``x,y,z``."""
    if text in VIEW_NAMES:
        return text
    try:
        v = tuple(float(c) for c in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not any(v):
        raise argparse.ArgumentTypeError(f"a view is one of {', '.join(VIEW_NAMES)} or a "
                                         f"viewpoint x,y,z, got {text!r}")
    return v  # type: ignore[return-value]


def size_arg(text: str) -> tuple[int, int]:
    try:
        if "x" in text.lower():
            a, b = text.lower().split("x")
            w, h = int(a), int(b)
        else:
            w = h = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT or N, got {text!r}"
                                         ) from None
    if w < 2 or h < 2 or w > 8192 or h > 8192:
        raise argparse.ArgumentTypeError(f"size must be 2–8192 pixels, got {text!r}")
    return w, h




class _UsageError(Exception):
    """A command line argparse rejects; the message is the whole error line."""


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, like every other error, pointing at ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{self.prog}: error: {message} (see `{self.prog} --help`)")


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                        help="print the result as one JSON object on stdout")
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the full traceback on error")
    parser = _Parser(
        prog="vdanim", description="Sketch-driven, view-dependent 3D character animation "
        "(Chaudhuri, Kalra & Banerjee 2004). Each subcommand runs one stage of the paper on "
        "a project folder; `vdanim COMMAND --help` for its options.",
        epilog="exit codes: 0 ok, 1 a stage failed its check, 2 bad input, 3 not available "
        "yet, 4 missing dependency, 5 internal error, 130 interrupted, 143 terminated, 141 "
        "output pipe closed (docs/cli.md)")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on error")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object on stdout")
    parser.add_argument("--version", action="version",
                        version=f"vdanim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name: str, help_: str, handler: str, description: str | None = None,
            **defaults: Any) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=description or help_,
                           parents=[common])
        p.set_defaults(handler=handler, **defaults)
        return p

    def sketch_opts(p: argparse.ArgumentParser, add: bool) -> None:
        keep = "" if add else "; default: as it is"
        p.add_argument("--view", metavar="VIEW", type=view_arg,
                       help="the view the sketch was drawn from: " + ", ".join(VIEW_NAMES)
                       + f", or a viewpoint x,y,z (a hint the camera fit keeps){keep}")
        p.add_argument("--view-tolerance", type=float, metavar="DEG",
                       help="how far (degrees) the camera may be from --view (default 30)")
        p.add_argument("--stretch", action=argparse.BooleanOptionalAction, default=None,
                       help="fit the bones' lengths to the drawing with the pose (squash and "
                       f"stretch; default: on for an auto camera with joint marks){keep}")
        p.add_argument("--silhouette", action=argparse.BooleanOptionalAction, default=None,
                       help="fit the key model's outline to the drawn figure (a mask file "
                       f"<sketch>.mask.png beside the image overrides the automatic one){keep}")
        p.add_argument("--robust", action=argparse.BooleanOptionalAction, default=None,
                       help="fit the camera robustly, rejecting mis-clicked rigid marks"
                       + keep)
        p.add_argument("--threshold", type=float, metavar="PX",
                       help="the robust fit's inlier threshold, pixels")

    def stage_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("folder", help="the project folder")
        p.add_argument("sketches", nargs="*", metavar="SKETCH", default=[],
                       help="sketch names (default: every sketch)")
        p.add_argument("--recompute", action="store_true",
                       help="run the stage again even if its result is cached")
        p.add_argument("--max-rms", default=DEFAULT_MAX_RMS, metavar="LIMIT",
                       help="fail (exit 1) when a stage's RMS residual exceeds this: a "
                       "percentage of the marked figure's height (e.g. 1%%) or pixels (e.g. "
                       "5px; a bare number is pixels); default "
                       + DEFAULT_MAX_RMS.replace("%", "%%"))

    p = add("new", "create a project folder", "new")
    p.add_argument("folder", help="the folder to create (may exist, without project.json)")
    p.add_argument("--character", default="mannequin",
                   help="'mannequin' (default) or a character file: .glb/.gltf with a skin, "
                   ".obj/.ply with --skeleton, or .npz; it is copied into the project")
    p.add_argument("--skeleton", help="the skeleton JSON of an .obj/.ply mesh")
    p.add_argument("--name", help="project name (default: the folder's name)")

    p = add("add-sketch", "add a sketch image (PNG/JPEG) to a project", "add_sketch")
    p.add_argument("folder", help="the project folder")
    p.add_argument("image", help="the sketch image; copied into sketches/")
    p.add_argument("--name", help="sketch name (default: the image's file name)")
    p.add_argument("--camera-model", default="auto", choices=SKETCH_CAMERA_MODELS,
                   help="camera to recover (default auto: chosen among them by GRIC; see "
                   "docs/camera.md)")
    p.add_argument("--scale", type=float, help="pixels per metre (orthographic only)")
    p.add_argument("--refine-camera", action="store_true",
                   help="refine the camera and the pose together on every mark (the pose "
                   "stage; for close projective views fitted to a torso)")
    sketch_opts(p, add=True)

    p = add("mark", "set a sketch's marks from a JSON or CSV file of pixel positions",
            "mark")
    p.add_argument("folder", help="the project folder")
    p.add_argument("sketch", help="the sketch's name")
    p.add_argument("marks", help="marks file: .json ({rigid, joints, points}) or .csv "
                   "(kind,name,x,y); see docs/cli.md")
    p.add_argument("--replace", action="store_true",
                   help="drop the sketch's old marks first (default: merge, new ones win)")
    p.add_argument("--refine-camera", action=argparse.BooleanOptionalAction, default=None,
                   help="refine the camera and the pose together on every mark (saved in "
                   "project.json as refine_camera; default: leave it as it is)")
    p.add_argument("--camera-model", choices=SKETCH_CAMERA_MODELS,
                   help="camera to recover (default: as the marks file says, else as it is)")
    p.add_argument("--mapping", metavar="JSON",
                   help="keypoint → joint mapping for a COCO or OpenPose file (built in for "
                   "the mannequin): {\"map\": {keypoint: joint}, \"rigid\": [joints]}")
    p.add_argument("--person", type=int, metavar="N",
                   help="which person of a keypoint file (default: the one with the most "
                   "keypoints)")
    sketch_opts(p, add=False)

    p = add("status", "list the sketches, their marks and what is cached", "status")
    p.add_argument("folder", help="the project folder")
    p.add_argument("--joints", action="store_true",
                   help="also list the character's joint and surface point names")

    stage_opts(add("camera", "recover each sketch's camera from its rigid marks (§4.2)",
                   "stage", stage="camera"))
    stage_opts(add("pose", "pose the skeleton to each sketch's joint marks (Algorithm 1)",
                   "stage", stage="pose"))
    stage_opts(add("deform", "deform the mesh to each sketch's point marks (Algorithm 2)",
                   "stage", stage="deformation"))
    p = add("build", "all stages for every sketch, then the view sphere (§5)", "build")
    stage_opts(p)
    p.add_argument("--obj", metavar="DIR",
                   help="also write each key model (the posed, deformed mesh) as DIR/SKETCH.obj")

    p = add("render", "render the animation (frames, MP4, GIF) along the camera path",
            "render")
    p.add_argument("folder", help="the project folder")
    p.add_argument("--out", help="output folder (default: FOLDER/render)")
    p.add_argument("--preset", choices=("orbit", "freeze_frame", "crane"),
                   help="use a preset camera path instead of the project's")
    p.add_argument("--size", type=size_arg,
                   help="frame size WIDTHxHEIGHT (or N); odd sizes are rounded down to even "
                   "(H.264 needs even sizes)")
    p.add_argument("--fps", type=float, help="frames per second (default: the project's)")
    p.add_argument("--duration", type=float, help="seconds (preset or orbit paths)")
    p.add_argument("--frames", type=int, help="number of frames (default: duration × fps)")
    p.add_argument("--style", choices=("toon", "plain"), help="look (default: the project's)")
    p.add_argument("--format", default="mp4,gif",
                   help="comma-separated outputs: mp4, gif, png (default mp4,gif)")

    p = add("sheet", "the match sheet: each sketch, its key model, the model over the sketch",
            "sheet")
    p.add_argument("folder", help="the project folder")
    p.add_argument("--out", help="PNG path (default: FOLDER/render/match_sheet.png)")
    p.add_argument("--panel", type=int, default=320, help="panel size, pixels (default 320)")

    p = add("export", "export the shot as glTF 2.0 with the view-dependent data", "export",
            "Write the project's shot as glTF 2.0: --form baked (the key models as morph "
            "targets, the camera path and the weights along it animated: plays in any glTF "
            "viewer) or --form rigged (skin, key poses and offsets, IK animations, key "
            "cameras, for live cameras through the VDANIM_view_dependent extension).")
    p.add_argument("folder", help="the project folder")
    p.add_argument("-o", "--out", required=True, metavar="FILE",
                   help="the file to write: .glb (one file) or .gltf (+ .bin beside it)")
    p.add_argument("--form", default="baked", choices=("baked", "rigged"),
                   help="baked (default) or rigged")
    p.add_argument("--max-influences", type=int, default=4, choices=(4, 8),
                   help="joint weights per vertex of the rigged form (default 4)")
    p.add_argument("--fps", type=float,
                   help="animation samples per second (default: the project's render fps)")
    p.add_argument("--viewer", action="store_true",
                   help="also write viewer.html beside the file (three.js, orbit the export)")
    p.add_argument("--blender-addon", action="store_true",
                   help="also write the Blender add-on that imports rigged exports "
                   "(vdanim_import.zip beside the file)")

    p = add("edit", "open the project in the editor (a local web server; docs/editor.md)",
            "edit", "Serve the interactive editor for a project on 127.0.0.1 and open it in "
            "a browser: drag marks onto the sketches, recover and correct cameras, pose, "
            "deform, edit the skeleton and lattice, orbit the view sphere, play and render "
            "the timeline. Every edit is saved in the project folder. Ctrl-C stops it.")
    p.add_argument("folder", help="the project folder")
    p.add_argument("--port", type=int, metavar="N",
                   help="port on 127.0.0.1 (default 8765, or a free one when it is taken)")
    p.add_argument("--no-browser", action="store_true",
                   help="only print the URL (with its token); do not open a browser")

    p = add("demo", "run the whole paper on the bundled mannequin example", "demo",
            "Run the whole pipeline on examples/mannequin (six sketches): cameras, poses, "
            "deformations, view sphere; write an orbit animation (MP4, GIF), the match "
            "sheet and a summary to --out.")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--frames", type=int, help="frames of the orbit (default 96)")
    p.add_argument("--size", type=int, help="frame size, pixels (default 512)")
    p.add_argument("--example", help="the example project folder (default: the bundled one)")
    p.add_argument("--camera-only", action="store_true",
                   help="only the synthetic camera-recovery showcase (§4.2), no rendering")
    return parser


def exit_code(exc: BaseException) -> int:
    if isinstance(exc, NotAvailableError):
        return EXIT_NOT_AVAILABLE
    if isinstance(exc, MissingDependencyError):
        return EXIT_MISSING_DEPENDENCY
    if isinstance(exc, RenderBackendError):
        return EXIT_MISSING_DEPENDENCY
    if isinstance(exc, VdanimError | OSError):
        return EXIT_BAD_INPUT
    return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    interrupt.install()
    interrupt.reset()
    try:
        return _main(argv)
    except KeyboardInterrupt as exc:   # while the command line was parsed: nothing written yet
        code = EXIT_TERMINATED if isinstance(exc, interrupt.Terminated) else EXIT_INTERRUPTED
        what = "terminated" if code == EXIT_TERMINATED else "interrupted"
        print(f"vdanim: {what} before the command started; nothing was changed", file=sys.stderr)
        return code
    except BrokenPipeError:   # the reader went away (`vdanim … | head`): stop quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_BROKEN_PIPE


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # argparse: --help/--version (0)
        return int(exc.code or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        if "--json" in argv:   # a script asked for JSON: it gets an object, error included
            words = [a for a in argv if not a.startswith("-")]
            Output(words[0] if words else "", True).finish_error(EXIT_BAD_INPUT, str(exc))
        return EXIT_BAD_INPUT
    if not getattr(args, "handler", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    if hasattr(args, "rest"):   # a not-yet command takes its arguments whole, --json too
        args.json = getattr(args, "json", False) or "--json" in args.rest
        args.debug = getattr(args, "debug", False) or "--debug" in args.rest
    out = Output(args.command, bool(getattr(args, "json", False)))
    try:
        # the commands load the whole pipeline (numpy, scipy): only once one runs, so that
        # --help and usage errors answer at once
        from vdanim.cli import commands

        return out.finish(int(getattr(commands, args.handler)(args, out)))
    except KeyboardInterrupt as exc:
        return _stopped(args.command, out, exc)
    except BrokenPipeError:
        raise
    except Exception as exc:  # one line, never a traceback (unless --debug)
        if interrupt.requested():   # the signal's KeyboardInterrupt turned into another error
            try:                    # on its way up (an extension module's import fails with
                interrupt.check()   # ImportError when Ctrl-C lands in it): an interruption
            except KeyboardInterrupt as stop:
                return _stopped(args.command, out, stop)
        if getattr(args, "debug", False):
            raise
        code = exit_code(exc)
        msg = " ".join(str(exc).split()) or type(exc).__name__
        if code == EXIT_INTERNAL:
            msg = (f"internal error: {type(exc).__name__}: {msg} (a bug in vdanim; rerun "
                   "with --debug for the traceback and report it)")
        elif isinstance(exc, OSError) and not isinstance(exc, VdanimError):
            where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
            msg = f"{exc.strerror or msg}:{where}" if exc.strerror else msg
        print(f"vdanim {args.command}: error: {msg}", file=sys.stderr)
        if out.json:
            out.finish_error(code, msg)
        return code


def _stopped(command: str, out: Output, exc: KeyboardInterrupt) -> int:
    """Ctrl-C (130) or SIGTERM (143) during a command: one line, and the JSON object."""
    code = EXIT_TERMINATED if isinstance(exc, interrupt.Terminated) else EXIT_INTERRUPTED
    what = "terminated" if code == EXIT_TERMINATED else "interrupted"
    msg = f"{what}; files being written were left as they were before"
    print(f"vdanim {command}: {msg}", file=sys.stderr)
    if out.json:
        out.finish_error(code, msg)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
