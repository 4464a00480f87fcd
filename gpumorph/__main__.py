"""``python -m gpumorph`` and the ``gpumorph`` command: gpumorph.cli.main, loaded here so that a
Ctrl-C while its imports run (Warp, numpy: a second or more) is one line and exit 130."""
import sys


def entry() -> int:
    try:
        from gpumorph.cli import main
    except KeyboardInterrupt:
        argv = sys.argv[1:]
        if "--log-format=json" in argv or any(a == "--log-format" and b == "json" for a, b in zip(argv, argv[1:])):
            print('{"event": "error", "error": "interrupted", "message": "", "exit_code": 130}', file=sys.stderr)
        else:
            print("gpumorph: interrupted", file=sys.stderr)
        return 130
    return main()


if __name__ == "__main__":
    sys.exit(entry())
