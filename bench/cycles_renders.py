"""What bench/rendered_transport.py and bench/rendered_coaxial.py share: their command line
(APTK [OUTDIR] [--option value ...]) and the Cycles transports they render once and reuse."""
import os, shutil, subprocess, sys

HERE = os.path.dirname(os.path.abspath(__file__))


def command_line(default_outdir, defaults):
    """(aptk, outdir, options): the aptk binary, the results folder (created), and `defaults`
    with the values given on the command line."""
    argv = sys.argv
    aptk = os.path.abspath(argv[1]) if len(argv) > 1 else "build/cli/aptk"
    outdir = argv[2] if len(argv) > 2 and not argv[2].startswith("--") else default_outdir
    args = argv[2:] if len(argv) > 2 and argv[2].startswith("--") else argv[3:]
    options = dict(defaults)
    for k in options:
        if k in args:
            options[k] = args[args.index(k) + 1]
    os.makedirs(outdir, exist_ok=True)
    return aptk, outdir, options


def render(path, options, *flags):
    """Renders scripts/blender/transport.py into `path` with these options and flags, unless
    `path` exists."""
    if os.path.exists(path):
        return
    if not shutil.which("blender"):
        sys.exit("blender is not installed (Debian's blender package): cannot render the transport")
    # --python-exit-code: a failing script (Blender's Python without numpy, say) fails the run,
    # where Blender alone would exit 0 without writing the file.
    subprocess.run(["blender", "-b", "--python-exit-code", "1", "-P", os.path.join(HERE, "..", "scripts", "blender", "transport.py"), "--", path,
                    *flags, *sum(([k, v] for k, v in options.items()), [])], check=True, stdout=subprocess.DEVNULL)
