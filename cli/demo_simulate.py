"""Demo step: simulate the machined program against the prismatic part and draw the picture."""
from __future__ import annotations


def run(ctx) -> None:
    from cam.cutters import parse_cutter
    from cli.simulate import run_simulation

    ctx.section("simulate: the machined program cut into virtual stock, checked against the part")
    gcode, part, tool = (ctx.artifacts.get(k) for k in ("gcode", "part", "tool"))
    if gcode is None or part is None:
        missing = [k for k, v in (("gcode", gcode), ("part", part)) if v is None]
        ctx.echo(f"skipped: no {' and no '.join(missing)} from the earlier steps")
        return
    tools = ctx.artifacts.get("tools")  # {number: spec} when the program changes tools
    cutter = ({int(k): parse_cutter(v) for k, v in tools.items()} if isinstance(tools, dict)
              else parse_cutter(tool or "flat:6"))
    png = ctx.out / "simulate.png"
    r = run_simulation(gcode, cutter=cutter, part=part, tolerance=0.02, png=png)
    c = r["comparison"]
    g = r["grid"]
    ctx.echo(f"{r['program']}: {r['moves']} moves with {r['tool']} on {g['nx']} x {g['ny']} cells "
             f"of {max(g['dx_mm'], g['dy_mm']):.3g} mm, simulated in {r['simulate_s']:.2f} s")
    ctx.echo(f"removed {r['removed_volume_mm3']:.0f} mm³; max gouge {c['max_gouge_mm']:.4f} mm, "
             f"max leftover {c['max_leftover_mm']:.3f} mm, RMS {c['rms_mm']:.3f} mm")
    for p in r["problems"][:5]:
        ctx.echo(f"  problem: {p}")
    ctx.echo(f"result: {'OK' if r['ok'] else 'FAILED'}; picture {png}")
    ctx.artifacts["simulate_png"] = png
