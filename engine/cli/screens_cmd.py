"""``sac screens``: the screens a fullscreen projector can be opened on, by name."""

from __future__ import annotations

from engine.cli.explain import add_command
from engine.errors import SacError
from engine.rigs.schema import load_rig


def _screens(args) -> int:
    # Qt is imported only here (the fullscreen adapter), never by ``import engine``; without a
    # display Qt would abort the process, so that is asked first.
    from engine.devices.display import display_problem
    from engine.devices.fullscreen import available_screens

    problem = display_problem(command="sac screens")
    if problem:
        raise SacError(problem)

    native = None
    if args.rig:
        native = tuple(reversed(load_rig(args.rig).projector.size_rc))
    for name, (width, height), dpr in available_screens():
        fits = ""
        if native is not None:
            fits = "  fits the projector" if (width, height) == native else \
                f"  does not match the projector's {native[0]}x{native[1]}"
        print(f"{name}\t{width}x{height} px\tdevice pixel ratio {dpr:g}{fits}")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "screens", summary="list screens by name for --projector fullscreen:NAME",
                    example="sac screens --rig demo", details="Needs a display (DISPLAY or "
                    "WAYLAND_DISPLAY); says which screen has the projector's native size.")
    p.add_argument("--rig", default=None, help="also say which screens match this rig's projector size")
    p.set_defaults(func=_screens)
