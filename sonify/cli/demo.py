"""``sonify demo``: render the built-in street scene (no input needed) to demo.wav, demo.png (with
its timeline picture demo.timeline.png) and the belt files of the varde-belt preset on the same scene."""

from __future__ import annotations

from pathlib import Path

from sonify.cli._common import plan_render, report, resolve_preset, write_outputs
from sonify.cli.progress import Progress, ProgressWriter, add_quiet_option
from sonify.errors import SonifyError

NAME = "demo"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="render the built-in street scene (no input needed)")
    p.add_argument("-o", "--out", default=".", help="output folder (created if missing; default .)")
    p.add_argument("--preset", default="visual-system", help="preset name or file (default %(default)s)")
    add_quiet_option(p)


def describe(obj) -> str:
    """One plain-text phrase for a scene object: what, where (x to the right, y ahead, metres), moving."""
    if obj.kind == "wall":
        (x1, y1), (x2, y2) = obj.start_m, obj.end_m
        where = f"from x {x1:+.1f} m, y {y1:.1f} m to x {x2:+.1f} m, y {y2:.1f} m"
    else:
        where = f"at x {obj.x_m:+.1f} m, y {obj.y_m:.1f} m"
    moving = ", approaching" if obj.velocity_mps[1] < 0 else (", moving" if any(obj.velocity_mps) else "")
    return f"{obj.name or obj.kind} ({obj.kind}) {where}{moving}"


def run(args) -> int:
    import hashlib
    from importlib import resources

    from sonify.params import tomllib
    from sonify.inputs.timeline import scene_timeline
    from sonify.render.offline import render_offline
    from sonify.scene import Scene

    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SonifyError(f"{out_dir}: exists and is not a folder")
    if not out_dir.exists() and out_dir.suffix.lower() in (".wav", ".json", ".png", ".csv", ".npz"):
        raise SonifyError(f"{out_dir}: -o of sonify demo names a folder (it writes demo.wav, demo.json, demo.png "
                          f"and the belt files into it), not a {out_dir.suffix} file; e.g. -o demo-out")
    out_dir.mkdir(parents=True, exist_ok=True)
    plan = plan_render(str(out_dir / "demo.wav"), str(out_dir / "demo.png"), str(out_dir / "demo.belt.csv"),
                       str(out_dir / "demo.belt.wav"), args=args)
    resolved = resolve_preset(args.preset, [])
    source = resources.files("sonify") / "data" / "demo-street.toml"
    text = source.read_text(encoding="utf-8")
    scene = Scene.from_table(tomllib.loads(text), where="built-in demo scene")
    identity = {"kind": "scene", "path": "builtin:demo-street", "sha256": hashlib.sha256(text.encode()).hexdigest()}
    timeline = scene_timeline(scene, resolved, 15.0, None, identity)
    print(f"scene '{scene.name}', {scene.duration_s:.1f} s: " + "; ".join(describe(o) for o in scene.objects))
    print(f"preset {resolved.preset.name} (encoder {resolved.preset.encoder}), grid "
          f"{resolved.grid.rows}x{resolved.grid.cols}, {resolved.audio.sample_rate} Hz")
    # The belt files come from the belt preset on the same scene: what a walker wearing both feels.
    belt_preset = resolve_preset("varde-belt", [])
    belt_result = render_offline(scene_timeline(scene, belt_preset, 15.0, None, identity), belt_preset)

    def render(wav_out):
        result = render_offline(timeline, resolved, snapshots=4, wav=ProgressWriter(wav_out, progress))
        result.schedule = belt_result.schedule
        result.sidecar["belt"] = {"preset": belt_preset.preset.name, "events": belt_result.sidecar["events"]}
        return result

    with Progress("demo", timeline.duration_s, "s", quiet=args.quiet) as progress:
        result = write_outputs(render, resolved, plan, "FLOAT",
                               f"sonify demo - {scene.name} - preset {resolved.preset.name}")
    report(result, plan)
    print(f"belt preset {belt_preset.preset.name} on the same scene: {result.schedule.motors} motors, "
          f"{len(result.schedule)} changes")
    return 0
