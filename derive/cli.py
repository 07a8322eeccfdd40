"""The ``shh`` command line."""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys

DEFAULT_LMAX = 8


def positive_int(name: str, least: int = 1):
    """argparse type for an option that takes an integer >= ``least`` (the message names the option)."""
    kind = "a positive" if least == 1 else "a non-negative" if least == 0 else "an"
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {kind} integer, got {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{name} must be at least {least}, got {value}")
        return value
    return parse


def non_negative_int(name: str):
    return positive_int(name, least=0)


positive_bound = positive_int("--lmax")


def check_writable(path: str) -> None:
    """Fail before any work if ``path`` cannot be written (so nothing is computed and lost)."""
    if os.path.isdir(path):
        raise SystemExit(f"shh: error: --out {path!r} is a directory, expected a file path")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise SystemExit(f"shh: error: --out {path!r}: directory {parent!r} does not exist")
    if os.path.exists(path) and not os.access(path, os.W_OK) or not os.access(parent, os.W_OK):
        raise SystemExit(f"shh: error: --out {path!r} is not writable")


def write_output(text: str, out: str | None) -> None:
    if out is None:
        sys.stdout.write(text)
        return
    try:
        with open(out, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    except OSError as exc:
        raise SystemExit(f"shh: error: cannot write --out {out!r}: {exc.strerror}") from None


def _progress(bar):
    """``run_audit``'s ``progress(done, total, item)`` callback, drawn on ``bar`` (a
    :func:`derive.progress.bar`): the count, and the item being checked as its note."""
    def progress(done, total, item):
        bar.total = total
        bar.set_postfix_str("" if item is None else f"Eq. {item.equation} {item.item}"[:40], refresh=False)
        bar.update(done - bar.n)
    return progress


def cmd_audit(args) -> int:
    from .audit import run_audit
    from .audit.report import to_json, to_markdown
    from .progress import bar

    if args.out is not None:
        check_writable(args.out)
    with bar(None, "shh audit", unit="items") as items:     # drawn only on a terminal
        results = run_audit(args.lmax, progress=_progress(items))
    text = to_json(results) if args.format == "json" else to_markdown(results, args.lmax)
    write_output(text, args.out)
    return 0


def band_list(text: str) -> tuple[int, ...]:
    """argparse type for --bands: '1-16', '4', '2,4,8' or '1-4,8'; each in 1..MAX_BANDS."""
    from .conventions import MAX_BANDS
    bands = set()
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r} is not a number or a range like 1-{MAX_BANDS}") from None
        if not (1 <= a <= b <= MAX_BANDS):
            raise argparse.ArgumentTypeError(f"{part!r} must lie within 1-{MAX_BANDS} (L bands = L*L coefficients)")
        bands.update(range(a, b + 1))
    return tuple(sorted(bands))


def choice_list(name: str, allowed: tuple[str, ...]):
    """argparse type for a comma-separated subset of ``allowed``, kept in ``allowed`` order."""
    def parse(text: str) -> tuple[str, ...]:
        got = [w.strip() for w in text.split(",") if w.strip()]
        bad = [w for w in got if w not in allowed]
        if bad or not got:
            raise argparse.ArgumentTypeError(
                f"{', '.join(bad) or 'nothing'} not among {', '.join(allowed)}")
        return tuple(a for a in allowed if a in got)
    return parse


def level_list(text: str):
    """argparse type for --levels: a comma-separated subset of value, grad, hessian (as Levels)."""
    from .conventions import LEVELS, Level
    return tuple(Level(name) for name in choice_list("levels", tuple(l.value for l in LEVELS))(text))


def cmd_generate(args) -> int:
    from .codegen.emit import OutputFolderError, render_all, write_all
    from .codegen.options import GenerateOptions

    out = args.out
    if os.path.exists(out) and not os.path.isdir(out):
        raise SystemExit(f"shh: error: --out {out!r} exists and is not a directory")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise SystemExit(f"shh: error: --out {out!r}: cannot create it in {parent!r}")
    options = GenerateOptions(bands=args.bands, levels=args.levels, backends=args.backends,
                              precisions=args.precision, condon_shortley=not args.no_condon_shortley,
                              methods=args.methods)
    files = render_all(options, progress=True)
    try:
        written = write_all(files, out)
    except OutputFolderError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    print(f"shh generate: wrote {len(written)} files under {out}", file=sys.stderr)
    return 0


def cmd_opcount(args) -> int:
    from .figures import opcount_json, opcount_markdown, opcount_table, plot_opcount

    if args.out is not None:
        check_writable(args.out)
    if args.plot is not None:
        check_writable(args.plot)
    rows = opcount_table(args.bands, progress=True, source=args.source)
    write_output(opcount_json(rows) if args.format == "json" else opcount_markdown(rows), args.out)
    if args.plot is not None:
        for path in plot_opcount(rows, args.plot):
            print(f"shh opcount: wrote {path}", file=sys.stderr)
    return 0


def cmd_bench(args) -> int:
    from .bench import report, run

    for path in (args.out, args.json, args.plot):
        if path is not None:
            check_writable(path)
    if args.from_json is not None:                     # re-render a measured run, measuring nothing
        try:
            with open(args.from_json, encoding="utf-8") as fh:
                result = report.from_json(fh.read())
        except (OSError, ValueError) as exc:
            raise SystemExit(f"shh: error: --from-json {args.from_json!r}: {exc}") from None
    else:
        result = run.bench(bands=args.bands, levels=args.levels, points=args.points,
                           threads=1 if args.threads == "1" else "all", samples=args.samples, stream=not args.no_stream,
                           progress=lambda msg: print(f"shh bench: {msg}", file=sys.stderr, flush=True))
    write_output(report.to_json(result) if args.format == "json" else report.to_markdown(result), args.out)
    if args.json is not None:
        write_output(report.to_json(result), args.json)
    if args.plot is not None:
        for path in report.plot_pareto(result, args.plot):
            print(f"shh bench: wrote {path}", file=sys.stderr)
    return 0


def depth_offsets(text: str) -> tuple[int, ...]:
    """argparse type for --sweep: comma-separated integer offsets such as -1,1."""
    try:
        offsets = tuple(int(part, 10) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--sweep takes integer offsets like -1,1, got {text!r}") from None
    if any(abs(k) > 10 for k in offsets):
        raise argparse.ArgumentTypeError(f"--sweep offsets must lie within -10..10, got {text!r}")
    return offsets


def cmd_scene(args) -> int:
    from .scene.run import planner, report, simulate
    from .scene.model.schema import SceneError, load_scene, packaged_scenes

    if args.list:
        for name in packaged_scenes():
            print(name)
        return 0
    specs = args.scenes or [None]
    try:
        scenes = [load_scene(spec) for spec in specs]
    except SceneError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    if args.sweep is not None and not args.compare:
        raise SystemExit("shh: error: --sweep needs --compare (it repeats the equal-time comparison)")
    if args.metrics and not args.compare:
        raise SystemExit("shh: error: --metrics needs --compare (it compares the metrics at the uniform grid's vertex count)")
    if args.uniform_cells is not None:
        scenes = [dataclasses.replace(s, grid=dataclasses.replace(s.grid, uniform_cells=args.uniform_cells))
                  for s in scenes]
    names = [s.name for s in scenes]
    if len(set(names)) != len(names):
        raise SystemExit(f"shh: error: scene names repeat ({', '.join(names)}); their images would overwrite each other")
    if args.explain:
        write_output("\n".join(planner.explain(planner.make_plan(s, compare=args.compare)) for s in scenes), args.out)
        return 0
    for path in (args.out, args.json):
        if path is not None:
            check_writable(path)
    if args.export_grid is not None:
        try:
            os.makedirs(args.export_grid, exist_ok=True)
        except OSError as exc:
            raise SystemExit(f"shh: error: --export-grid {args.export_grid}: {exc.strerror}") from None
    results = []
    for scene in scenes:
        progress = simulate.BuildProgress(enabled=False if args.quiet else None)   # None: on a terminal only
        print(f"shh scene: {scene.name} ({len(scene.lights)} lights)", file=sys.stderr, flush=True)
        images = None if args.images == "" else os.path.join(args.images, scene.name)
        depth = scene.grid.uniform_depth
        sweep = () if args.sweep is None else \
            tuple(depth + k for k in args.sweep if 0 <= depth + k <= scene.grid.max_depth)
        results.append(simulate.run(scene, compare=args.compare, images=images, progress=progress, sweep=sweep,
                                    repeats=args.repeats, threads=args.threads, metrics=args.metrics,
                                    export_grid=None if args.export_grid is None else
                                    os.path.join(args.export_grid, scene.name)))
        if results[-1].images is not None:
            print(f"shh scene: wrote images under {images}", file=sys.stderr)
        for path in results[-1].grid_files.values():
            print(f"shh scene: wrote the grid file {path}", file=sys.stderr)
    payload = results[0] if len(results) == 1 else results
    text = report.to_json(payload) if args.format == "json" else \
        report.to_markdown(results, image_root=args.image_link, compare=args.compare)
    write_output(text, args.out)
    if args.json is not None:
        write_output(report.to_json(payload), args.json)
    return 0


def cmd_scene_reference(args) -> int:
    from .scene.model import reference

    path = reference.REFERENCE if args.path is None else args.path
    try:
        current = reference.update(path, check=args.check)
    except OSError as exc:
        raise SystemExit(f"shh: error: cannot read or write {str(path)!r}: {exc.strerror}") from None
    if current:
        print(f"shh scene-reference: {path} is current", file=sys.stderr)
    elif args.check:
        print(f"shh scene-reference: the tables of {path} are not current; run shh scene-reference", file=sys.stderr)
        return 1
    else:
        print(f"shh scene-reference: rendered the tables of {path} afresh", file=sys.stderr)
    return 0


def cmd_interpolation_order(args) -> int:
    from .scene.studies import order
    if args.out is not None:
        check_writable(args.out)
    rows = order.measure(bands=args.bands, cells=args.cells)
    write_output(order.to_markdown(rows, args.bands), args.out)
    if args.plot is not None:
        order.plot(rows, args.plot)
    return 0


def cmd_stability(args) -> int:
    from .scene.studies import stability
    from .scene.model.schema import SceneError, load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    for path in (args.out, args.json):
        if path is not None:
            check_writable(path)
    say = (lambda row: None) if args.quiet else (lambda row: print(
        f"shh stability: {row.scene} {row.variant} depth {row.depth}: {row.psnr:.2f} dB, "
        f"{row.negative_pixels} negative pixels", file=sys.stderr, flush=True))
    study = stability.measure(scene, range(args.depths + 1), threads=args.threads, progress=say)
    packaged = [] if args.no_packaged else stability.packaged_rows(threads=args.threads, progress=say)
    write_output(stability.report(study, packaged, args.scene), args.out)
    if args.json is not None:
        write_output(stability.to_json(study, packaged), args.json)
    return 0


# the paper's scene class each packaged paper-class scene stands beside (derive.scene.studies.paper_table.PAPER)
PAPER_CLASSES = {"paper_object": "object", "paper_room": "room", "paper_regime_object": "object",
                 "paper_regime_room": "room"}


def _paper_scene(text: str) -> tuple:
    """SCENE or SCENE=CLASS (CLASS: object or room) -> (scene spec, class)."""
    spec, _, kind = text.partition("=")
    kind = kind or PAPER_CLASSES.get(spec, "object")
    if kind not in ("object", "room"):
        raise argparse.ArgumentTypeError(f"the paper's scene class must be object or room, got {kind!r} in {text!r}")
    return spec, kind


def levels_list(text: str) -> tuple:
    try:
        levels = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--levels must be comma-separated integers, e.g. 3,4,5,6, got {text!r}") from None
    if not levels or any(not 0 <= n <= 10 for n in levels) or len(set(levels)) != len(levels):
        raise argparse.ArgumentTypeError(f"--levels must be distinct integers in 0..10, got {text!r}")
    return tuple(sorted(levels))


def cmd_paper_table(args) -> int:
    from .scene.studies import paper_table
    from .scene.model.schema import SceneError, load_scene

    try:
        scenes = [(load_scene(spec), kind) for spec, kind in args.scenes]
    except SceneError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    for path in (args.out, args.json):
        if path is not None:
            check_writable(path)
    say = (lambda text: None) if args.quiet else (lambda text: print(f"shh paper-table: {text}", file=sys.stderr,
                                                                       flush=True))
    tables = []
    for scene, kind in scenes:
        images = None if args.images == "" else os.path.join(args.images, scene.name)
        try:
            tables.append(paper_table.measure(scene, kind, args.levels, args.threads, args.repeats, images, say))
        except ValueError as exc:
            raise SystemExit(f"shh: error: {exc}") from None
    write_output(paper_table.report(tables), args.out)
    if args.json is not None:
        write_output(paper_table.to_json(tables), args.json)
    return 0


def cmd_view(args) -> int:
    import tempfile
    from .scene.model.schema import SceneError, load_scene
    from .scene.run import simulate
    from .viewer import page, serve

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    if args.screenshot is not None:
        check_writable(args.screenshot)
    folder = args.out if args.out is not None else tempfile.mkdtemp(prefix=f"shh-view-{scene.name}-")
    print(f"shh view: {scene.name} ({len(scene.lights)} lights), building the {args.grid} grid"
          f"{'s' if args.grid == 'both' else ''}", file=sys.stderr, flush=True)
    progress = simulate.BuildProgress(enabled=False if args.quiet else None)
    try:
        page.write_page(scene, folder, args.grid, args.threads, progress)
    except page.ViewError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    print(f"shh view: wrote the page to {folder}", file=sys.stderr)
    if args.screenshot is not None:
        shown = None if args.grid == "both" else args.grid
        try:
            serve.screenshot(folder, args.screenshot, shown)
        except serve.BrowserError as exc:
            raise SystemExit(f"shh: error: {exc}") from None
        print(f"shh view: wrote the screenshot {args.screenshot}", file=sys.stderr)
        return 0
    if args.out is None or args.serve:
        serve.serve(folder, args.port)
    return 0


def cmd_view_timing(args) -> int:
    from .viewer import serve, timing

    for path in (args.out, args.json):
        if path is not None:
            check_writable(path)
    if args.images is not None:
        os.makedirs(args.images, exist_ok=True)
    rows = []
    for folder in args.folders:
        if not os.path.isfile(os.path.join(folder, "scene.json")):
            raise SystemExit(f"shh: error: {folder} is not a page folder (no scene.json): write one with shh view --out")
        shot = None if args.images is None else os.path.join(args.images, os.path.basename(os.path.normpath(folder)) + ".png")
        try:
            rows += timing.measure(folder, args.frames, shot)
        except serve.BrowserError as exc:
            raise SystemExit(f"shh: error: {exc}") from None
        print(f"shh view-timing: {folder}: " + ", ".join(f"{r.grid} {r.median_ms:.0f} ms" for r in rows
                                                         if r.scene == rows[-1].scene), file=sys.stderr)
    write_output(timing.report(rows), args.out)
    if args.json is not None:
        write_output(timing.to_json(rows), args.json)
    return 0


def cmd_estimators(args) -> int:
    from .scene.studies import estimators
    from .scene.model.schema import SceneError, load_scene

    try:
        scenes = [load_scene(spec) for spec in args.scenes]
    except SceneError as exc:
        raise SystemExit(f"shh: error: {exc}") from None
    for path in (args.out, args.json):
        if path is not None:
            check_writable(path)
    say = (lambda text: None) if args.quiet else (lambda text: print(f"shh estimators: {text}", file=sys.stderr,
                                                                       flush=True))
    metrics = tuple(args.metrics.split(",")) if args.metrics else estimators.METRICS
    for metric in metrics:
        if metric not in estimators.strategies.METRICS:
            raise SystemExit(f"shh: error: --metrics: {metric!r} is not one of {', '.join(estimators.strategies.METRICS)}")
    studies = []
    for scene in scenes:
        images = None if args.images == "" else args.images
        studies.append(estimators.measure(scene, args.width or None, metrics, estimators.RULES, args.threads,
                                          args.repeats, images, say))
    write_output(estimators.report(studies, args.width or None), args.out)
    if args.json is not None:
        write_output(estimators.to_json(studies), args.json)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shh",
        description="Spherical-harmonics Hessian toolkit: derive, audit and emit SH values, gradients, Hessians.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    audit = sub.add_parser(
        "audit", help="check every equation of the supplement against the ground truth",
        description="Check Eqs. (1)-(37) and Fig. 1 of the supplement line by line; report verdicts, "
                    "corrected forms and smallest counterexamples.")
    audit.add_argument("--lmax", type=positive_bound, default=DEFAULT_LMAX,
                       help=f"highest degree l checked (default {DEFAULT_LMAX})")
    audit.add_argument("--format", choices=("md", "json"), default="md", help="output format (default md)")
    audit.add_argument("--out", metavar="PATH", default=None, help="write to PATH instead of standard output")
    audit.set_defaults(func=cmd_audit)

    from .codegen.backends import BACKENDS
    from .codegen.methods import METHODS
    from .conventions import LEVELS, MAX_BANDS, PRECISIONS
    all_bands = tuple(range(1, MAX_BANDS + 1))
    gen = sub.add_parser(
        "generate", help="emit C++, GLSL and Python kernels from the Jinja templates",
        description="Emit SH value, gradient and Hessian kernels for the chosen band counts, levels, "
                    "backends and precisions into DIR/<backend>, replacing DIR as a whole (atomically).")
    gen.add_argument("--bands", type=band_list, default=all_bands,
                     help=f"band counts L (L*L coefficients): a list or ranges within 1-{MAX_BANDS} (default 1-{MAX_BANDS})")
    gen.add_argument("--levels", type=level_list, default=LEVELS,
                     help="derivative levels, comma-separated (default value,grad,hessian)")
    gen.add_argument("--backends", type=choice_list("backends", tuple(BACKENDS)), default=tuple(BACKENDS),
                     help=f"backends, comma-separated (default {','.join(BACKENDS)}): "
                          + "; ".join(f"{b.name}: {b.title}" for b in BACKENDS.values()))
    gen.add_argument("--precision", type=choice_list("precision", PRECISIONS), default=PRECISIONS,
                     help="precisions, comma-separated (default float,double; NumPy kernels follow their input)")
    gen.add_argument("--no-condon-shortley", action="store_true",
                     help="drop the Condon-Shortley phase (sphericart's convention)")
    gen.add_argument("--methods", type=choice_list("methods", tuple(METHODS)), default=("ssh",),
                     help="; ".join(f"{m.name}: {m.title} ({', '.join(m.backends)}; L <= {m.max_bands})"
                                    for m in METHODS.values()) + " (default ssh)")
    gen.add_argument("--out", metavar="DIR", default="generated", help="output folder (default generated)")
    gen.set_defaults(func=cmd_generate)

    op = sub.add_parser(
        "opcount", help="count the operations of the emitted kernels (the supplement's Fig. 2)",
        description="Count multiplications, additions, divisions, square roots and trigonometric calls of "
                    "the SSH, SCD and closed-form kernels per band count and level; optionally plot Fig. 2.")
    op.add_argument("--bands", type=band_list, default=all_bands,
                    help=f"band counts L within 1-{MAX_BANDS} (default 1-{MAX_BANDS}; each method stops at its own limit)")
    op.add_argument("--format", choices=("md", "json"), default="md", help="output format (default md)")
    op.add_argument("--out", metavar="PATH", default=None, help="write the table to PATH instead of standard output")
    op.add_argument("--from", dest="source", metavar="DIR", default=None,
                    help="read the counts from the C++ emitted under DIR (e.g. generated) instead of building "
                         "the kernels anew; both routes give the same numbers (tests check it)")
    op.add_argument("--plot", metavar="PATH", default=None,
                    help="write the figure as PATH.png and PATH.svg (a .png or .svg suffix is dropped)")
    op.set_defaults(func=cmd_opcount)

    bench = sub.add_parser(
        "bench", help="accuracy and time of every method and peer on the same directions, in one run",
        description="Time and score shh's C++ (SSH float/double, SCD, closed form, contracted), NumPy, "
                    "sphericart (C++ and Python), scipy and finite differences on the same directions, against "
                    "a 50-digit mpmath reference; in cache and streaming; with compute and memory bounds.")
    bench.add_argument("--bands", type=band_list, default=(2, 4, 8, 16), help="band counts (default 2,4,8,16)")
    bench.add_argument("--levels", type=level_list, default=LEVELS,
                       help="levels, comma-separated (default value,grad,hessian)")
    bench.add_argument("--points", type=positive_int("--points"), default=1000,
                       help="directions in the in-cache batch (default 1000)")
    bench.add_argument("--threads", choices=("1", "all"), default="1", help="1 (default) or all cores")
    bench.add_argument("--samples", type=positive_int("--samples"), default=7,
                       help="timed samples per measurement; the median is reported (default 7)")
    bench.add_argument("--no-stream", action="store_true", help="skip the streaming regime")
    bench.add_argument("--from-json", metavar="PATH", default=None,
                       help="re-render the report of a run from its JSON (--json) instead of measuring")
    bench.add_argument("--format", choices=("md", "json"), default="md", help="output format (default md)")
    bench.add_argument("--out", metavar="PATH", default=None, help="write to PATH instead of standard output")
    bench.add_argument("--json", metavar="PATH", default=None,
                       help="also write the JSON rows of the same run to PATH")
    bench.add_argument("--plot", metavar="PATH", default=None,
                       help="write the Pareto plot as PATH.png and PATH.svg")
    bench.set_defaults(func=cmd_bench)

    scene = sub.add_parser(
        "scene", help="simulate a spherical-light scene: SH lighting grid, adaptive refinement, images",
        description="Render a scene (TOML; see derive/scene/model/scenes/schema.md) lit by spherical lights through an SH "
                    "lighting grid, computing only what the scene needs (see --explain). With --compare, build a "
                    "uniform and an adaptive grid at equal construction time and report their error against the "
                    "exact per-pixel reference.")
    scene.add_argument("scenes", nargs="*", metavar="SCENE",
                       help="scene files or packaged scene names (default: the packaged 'default' scene)")
    scene.add_argument("--list", action="store_true", help="list the packaged scenes and exit")
    scene.add_argument("--explain", action="store_true", help="print the plan (what is computed and why) without running")
    scene.add_argument("--compare", action="store_true",
                       help="uniform vs adaptive grid at equal construction time, measured in the same run")
    scene.add_argument("--sweep", type=depth_offsets, default=None, metavar="OFFSETS",
                       help="with --compare, also compare at these offsets from each scene's grid.uniform_depth, "
                            "e.g. -1,1 (depths outside 0..grid.max_depth are left out)")
    scene.add_argument("--uniform-cells", choices=("occupied", "all"), default=None,
                       help="the uniform grid's cells, overriding each scene's grid.uniform_cells: occupied (an "
                            "occupancy grid) or all (every cell of the box, the paper's dense grid)")
    scene.add_argument("--metrics", action="store_true",
                       help="with --compare, also build an adaptive grid by every error metric (grid.metric) at the "
                            "uniform grid's vertex count and report which places vertices better")
    scene.add_argument("--repeats", type=positive_int("--repeats"), default=3,
                       help="with --compare: the uniform grid's time is the median of N builds and the adaptive grid "
                            "reported is the median of N builds with that budget (default 3)")
    scene.add_argument("--threads", type=non_negative_int("--threads"), default=1, metavar="N",
                       help="threads of the lighting kernel (grid vertices and the reference image); 0: all cores "
                            "(default 1)")
    scene.add_argument("--format", choices=("md", "json"), default="md", help="output format (default md)")
    scene.add_argument("--out", metavar="PATH", default=None, help="write the report to PATH instead of standard output")
    scene.add_argument("--json", metavar="PATH", default=None, help="also write the JSON figures to PATH")
    scene.add_argument("--images", metavar="DIR", default="shh-scenes",
                       help="write each scene's PNG images to DIR/<scene name> (default shh-scenes; '' for none)")
    scene.add_argument("--image-link", metavar="PREFIX", default=None,
                       help="in the Markdown report, link each scene's compare.png as PREFIX/<scene>/compare.png")
    scene.add_argument("--export-grid", metavar="DIR", default=None,
                       help="write each built grid to DIR/SCENE/{adaptive,uniform}.shhgrid (the grid file format: "
                            "derive/scene/grid/gridfile.py)")
    scene.add_argument("--quiet", action="store_true", help="no progress bar")
    scene.set_defaults(func=cmd_scene)

    ref = sub.add_parser(
        "scene-reference", help="render the key tables of the scene file reference from the scene model",
        description="Render the tables of keys, types, defaults and constraints in the scene file reference "
                    "(derive/scene/model/scenes/schema.md, between its '<!-- generated: ... -->' markers) from the "
                    "scene model's declared tables (derive/scene/model/reference.py); the prose stays as written.")
    ref.add_argument("--check", action="store_true", help="only check that the file is current (exit 1 if not)")
    ref.add_argument("--path", metavar="PATH", default=None,
                     help="the reference to render (default derive/scene/model/scenes/schema.md)")
    ref.set_defaults(func=cmd_scene_reference)

    stab = sub.add_parser(
        "stability", help="measure what keeps a lighting grid bounded near small lights",
        description="Uniform grids of a scene at every depth up to --depths, one rule at a time (the 1.25 r guard "
                    "before, the guard shells, the slope limiter, both), against the exact reference: PSNR, "
                    "negative pixels where the reference is positive, brightest pixel; then the method on every "
                    "packaged scene (derive/scene/studies/stability.py).")
    stab.add_argument("scene", nargs="?", default="near_lights",
                      help="scene file or packaged scene name (default near_lights, lights 2-5 radii from a mesh)")
    stab.add_argument("--depths", type=non_negative_int("--depths"), default=4, help="deepest uniform grid (default 4)")
    stab.add_argument("--threads", type=non_negative_int("--threads"), default=0, metavar="N",
                      help="threads of the builder and the reference (default 0: all cores)")
    stab.add_argument("--no-packaged", action="store_true", help="leave out the packaged scenes' rows")
    stab.add_argument("--out", metavar="PATH", default=None, help="write the Markdown report to PATH")
    stab.add_argument("--json", metavar="PATH", default=None, help="also write the JSON figures to PATH")
    stab.add_argument("--quiet", action="store_true", help="no progress lines")
    stab.set_defaults(func=cmd_stability)

    table = sub.add_parser(
        "paper-table", help="the paper's results table on paper-class scenes, side by side with the paper's",
        description="Per scene: the adaptive grid and dense and occupancy uniform grids at finest levels --levels, "
                    "with points, build times, render time and PSNR, the equal-time gains against both baselines, "
                    "the paper's figures beside them, and the images and PSNR-against-Tg plot "
                    "(derive/scene/studies/paper_table.py).")
    table.add_argument("scenes", nargs="*", type=_paper_scene, default=[("paper_object", "object"), ("paper_room", "room")],
                       metavar="SCENE[=CLASS]",
                       help="scene files or packaged names, each with the paper's scene class it stands beside "
                            "(object: the dragon, room: the living room; default paper_object paper_room)")
    table.add_argument("--levels", type=levels_list, default=(3, 4, 5, 6), help="uniform finest levels (default 3,4,5,6)")
    table.add_argument("--threads", type=non_negative_int("--threads"), default=0, metavar="N",
                       help="threads of the builds, the reference and the lookup (default 0: all cores)")
    table.add_argument("--repeats", type=positive_int("--repeats"), default=3,
                       help="median of N builds where a build takes under 2 s (default 3)")
    table.add_argument("--out", metavar="PATH", default=None, help="write the Markdown report to PATH")
    table.add_argument("--json", metavar="PATH", default=None, help="also write the JSON figures to PATH")
    table.add_argument("--images", metavar="DIR", default="shh-paper-table",
                       help="write each scene's images to DIR/<scene name> ('' for none)")
    table.add_argument("--quiet", action="store_true", help="no progress lines")
    table.set_defaults(func=cmd_paper_table)

    view = sub.add_parser(
        "view", help="a WebGL2 page that shades a scene from its lighting grids; served on localhost",
        description="Build the scene's grids with the C++ builder and write a static page (HTML, JavaScript, the "
                    "emitted GLSL ES shaders, the grid files, the meshes, and the reference and error images of the "
                    "scene file's camera), then serve it on 127.0.0.1 and print its URL. With --out the page is only "
                    "written (any static file server can host the folder); with --screenshot, headless Chromium "
                    "renders the scene file's camera to a PNG (derive/viewer).")
    view.add_argument("scene", metavar="SCENE", help="a scene file or a packaged scene's name")
    view.add_argument("--grid", choices=("both", "adaptive", "uniform"), default="both",
                      help="the grids built: both (at equal construction time, as shh scene --compare), or one")
    view.add_argument("--out", metavar="DIR", default=None,
                      help="write the page to DIR and stop (default: a temporary folder, then serve it)")
    view.add_argument("--serve", action="store_true", help="with --out: serve DIR afterwards")
    view.add_argument("--port", type=non_negative_int("--port"), default=8000, metavar="N",
                      help="the port on 127.0.0.1 (default 8000; 0: any free one)")
    view.add_argument("--screenshot", metavar="PNG", default=None,
                      help="render the scene file's camera in headless Chromium and write the canvas as PNG")
    view.add_argument("--threads", type=non_negative_int("--threads"), default=0, metavar="N",
                      help="threads of the builds and the reference (default 0: all cores)")
    view.add_argument("--quiet", action="store_true", help="no progress bar")
    view.set_defaults(func=cmd_view)

    vt = sub.add_parser(
        "view-timing", help="the viewer's frame time per grid, in headless Chromium",
        description="Open each page folder written by shh view --out in headless Chromium at the scene file's camera "
                    "and report, per grid, the median frame time (derive/viewer/timing.py).")
    vt.add_argument("folders", nargs="+", metavar="DIR", help="page folders (shh view SCENE --out DIR)")
    vt.add_argument("--frames", type=positive_int("--frames"), default=5, help="frames per grid (default 5)")
    vt.add_argument("--out", metavar="PATH", default=None, help="write the Markdown report to PATH")
    vt.add_argument("--json", metavar="PATH", default=None, help="also write the JSON figures to PATH")
    vt.add_argument("--images", metavar="DIR", default=None,
                    help="write each page's canvas (its default grid) to DIR/<folder name>.png")
    vt.set_defaults(func=cmd_view_timing)

    est = sub.add_parser(
        "estimators", help="which error estimate places an adaptive grid's vertices best (every metric and rule)",
        description="Per scene: every error metric (the oracle included) and hanging-vertex and twist-limiter rule, "
                    "the adaptive grid's PSNR at equal lit vertices and at equal time against uniform occupancy "
                    "grids at three levels, the oracle's headroom, and pictures of the cells "
                    "(derive/scene/studies/estimators.py).")
    est.add_argument("scenes", nargs="*", default=["paper_regime_object", "paper_regime_room", "paper_object",
                                                   "paper_room", "near_lights"],
                     metavar="SCENE", help="scene files or packaged names (default: the four paper-class scenes and "
                                           "near_lights)")
    est.add_argument("--metrics", default="", metavar="M,M", help="the metrics compared (default: all)")
    est.add_argument("--width", type=non_negative_int("--width"), default=512, metavar="N",
                     help="image width in pixels, the camera's aspect kept (default 512; 0: the scene's)")
    est.add_argument("--threads", type=non_negative_int("--threads"), default=0, metavar="N",
                     help="threads of the builds, the reference and the lookup (default 0: all cores)")
    est.add_argument("--repeats", type=positive_int("--repeats"), default=3,
                     help="median of N uniform builds for the equal-time budgets (default 3)")
    est.add_argument("--out", metavar="PATH", default=None, help="write the Markdown report to PATH")
    est.add_argument("--json", metavar="PATH", default=None, help="also write the JSON figures to PATH")
    est.add_argument("--images", metavar="DIR", default="shh-estimators",
                     help="write each scene's pictures to DIR/<scene name> ('' for none)")
    est.add_argument("--quiet", action="store_true", help="no progress lines")
    est.set_defaults(func=cmd_estimators)

    order = sub.add_parser(
        "interpolation-order", help="measure the order of accuracy of the grid interpolation schemes",
        description="Interpolate a smooth SH lighting field in cells of shrinking size h with every scheme "
                    "(taylor_blend, trilinear, hermite) and report the error against the exact lighting and "
                    "the measured order (derive/scene/studies/order.py).")
    order.add_argument("--bands", type=positive_int("--bands"), default=4, help="SH bands of the field (default 4)")
    order.add_argument("--cells", type=positive_int("--cells"), default=2000,
                       help="random cells (and points) per cell size (default 2000)")
    order.add_argument("--out", metavar="PATH", default=None, help="write the Markdown table to PATH")
    order.add_argument("--plot", metavar="PATH", default=None, help="write the log-log plot as PATH.png")
    order.set_defaults(func=cmd_interpolation_order)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
