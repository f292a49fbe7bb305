"""What a person with other capture software needs beside a calibration plan's manifest: a
printable checker board at its true size and a checklist to work through.

The board is SVG with its size in millimetres (``width="130mm"``), so any browser or vector
program prints it at scale (print at 100 %, no "fit to page"); the checklist is plain text
built from the manifest, one numbered line per thing to do, the groups in order.
"""

from __future__ import annotations

BOARD_FILE, CHECKLIST_FILE = "board.svg", "checklist.txt"


def board_svg(squares_rc: tuple[int, int], square_mm: float) -> str:
    """An SVG checker board of ``squares_rc`` (rows, cols) squares of ``square_mm``, black in
    the top-left corner, sized in mm for printing at scale."""
    rows, cols = squares_rc
    width, height = cols * square_mm, rows * square_mm
    cells = "".join(f'<rect x="{c * square_mm:g}" y="{r * square_mm:g}" width="{square_mm:g}" '
                    f'height="{square_mm:g}"/>'
                    for r in range(rows) for c in range(cols) if (r + c) % 2 == 0)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:g}mm" height="{height:g}mm" '
            f'viewBox="0 0 {width:g} {height:g}">\n'
            f'<title>sac calibration board: {rows} x {cols} squares of {square_mm:g} mm; print at '
            f'100 % and check one square measures {square_mm:g} mm</title>\n'
            f'<rect width="{width:g}" height="{height:g}" fill="white"/>\n'
            f'<g fill="black">{cells}</g>\n</svg>\n')


def checklist_text(manifest: dict, *, folder_name: str) -> str:
    """The plan's checklist: setup, then one line per group, then the command to run."""
    board, projector = manifest["board"], manifest["projector"]
    rows, cols = board["squares_rc"]
    prows, pcols = projector["shape_rc"]
    base = manifest["camera"]["base_exposure_s"]
    lines = [
        f"Calibration plan for rig {manifest['rig']!r}: {manifest['frames']} frames in "
        f"{len(manifest['groups'])} groups (manifest.json holds the same, for programs).",
        "",
        "Before you start",
        f"[ ] Print {BOARD_FILE} at 100 % (no fit to page): {rows} x {cols} squares of "
        f"{board['square_mm']:g} mm; measure one square, it must be {board['square_mm']:g} mm. "
        f"Glue it flat on a rigid plate.",
        "[ ] Have a flat diffuse white screen (matte card or foam board) at least as large.",
        f"[ ] The projector shows each projector/<name>.png fullscreen at {pcols} x {prows} px, "
        "unscaled: one image pixel per projector pixel (no scaling, keystone, colour management "
        "or 'enhancement').",
        f"[ ] Camera: manual exposure {base:g} s, fixed gain and focus, RAW or 16-bit TIFF.",
        f"[ ] After the projector shows a frame, wait {projector['wait_after_frame_s']:g} s "
        "before the exposure starts.",
        f"[ ] Save the capture of projector/<name>.png as frames/<name>.tiff (or .png, or the "
        "camera's RAW file with that name).",
        "",
        "Groups (do what the line says before the group's first frame)",
    ]
    for k, group in enumerate(manifest["groups"], 1):
        first, last = group["frames"][0]["name"], group["frames"][-1]["name"]
        factors = sorted({f["exposure_factor"] for f in group["frames"]})
        exposure = "" if factors == [1.0] else (
            f" Exposure per frame (manifest exposure_factor x {base:g} s): "
            f"{' / '.join(f'{v:g}' for v in factors)}.")
        lines.append(f"[ ] {k}. frames {first}-{last} ({len(group['frames'])}): "
                     f"{group['instruction']}{exposure}")
    lines += ["", "Then", f"[ ] sac calibrate --from {folder_name} --out calib.json", ""]
    return "\n".join(lines)
