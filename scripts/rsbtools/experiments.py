"""`rsb experiment NAME`: in-process experiments on the simulator's models, printing figures beside the thesis's."""
from __future__ import annotations

import json
import time
from pathlib import Path

import yaml

from . import paths

SIM_CONFIG = paths.SRC / "rsb_sim" / "config" / "sim.yaml"
BARREL_CONFIG = paths.SRC / "rsb_barrel" / "config" / "barrel.yaml"


def configured_plant(seed: int = 7):
    """PlantParams and OdometryErrors exactly as sim_node gets them from its config YAML."""
    from rsb_sim.dynamics import params_from_flat
    params = yaml.safe_load(SIM_CONFIG.read_text())["sim_node"]["ros__parameters"]
    flat = {f"{group}.{k}": v for group in ("plant", "odometry") for k, v in params.get(group, {}).items()}
    return params_from_flat(flat, seed=seed)


def configured_controller(**override):
    """A ControllerConfig factory with barrel_node's parameters from its config YAML (plus `override`)."""
    import functools

    from rsb_barrel.local_controller import PARAMETERS, ControllerConfig
    from rsb_barrel.schemes import TrackingGains
    p = yaml.safe_load(BARREL_CONFIG.read_text())["/**"]["ros__parameters"]
    kw = {k: p[k] for k in PARAMETERS}
    kw["tracking"] = TrackingGains(**p["tracking"])
    kw.update({k: v for k, v in override.items() if v is not None})
    return functools.partial(ControllerConfig, **kw)


def _report_dir(args, name: str) -> Path:
    out = Path(args.report) if args.report else paths.RUNS / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    return out


def _schemes(args):
    from rsb_barrel.schemes import SCHEMES
    if args.scheme is None:
        return list(SCHEMES)
    if args.scheme not in SCHEMES:
        raise ValueError(f"--scheme must be one of {', '.join(SCHEMES)}, got {args.scheme!r}")
    return [args.scheme]


def _law(args, scheme: str) -> int:
    """The time law of a scheme's runs: --time-law, else the scheme's own (repeat_experiment.SCHEME_LAW)."""
    from rsb_common import time_law
    from rsb_experiments.repeat_experiment import SCHEME_LAW
    if args.time_law is None:
        return SCHEME_LAW[scheme]
    try:
        return time_law.law_from_name(args.time_law)
    except ValueError as exc:
        raise ValueError(f"--time-law: {exc}") from None


def response(args) -> int:
    """Chapter 6.2.1: one move of (1 m, 1 m) in 5 s; Fig. 6-1 and 6-2 as PNG, figures as JSON."""
    from rsb_experiments.dynamic_response import run_response

    from . import figures
    schemes = _schemes(args)
    laws = {scheme: _law(args, scheme) for scheme in schemes}     # bad input is refused before anything is written
    plant, errors = configured_plant(seed=args.seed)
    out = _report_dir(args, "response")
    summary = {}
    print(f"{'scheme':<10}{'time law':>10}{'final error (cm)':>18}{'on-board (cm)':>15}{'saturated (s)':>15}   "
          "max wheel tracking error L, R (rad)")
    for scheme in schemes:
        cfg = configured_controller(scheme=scheme, control_period=args.period)(barrel_id=1)
        r = run_response(errors, plant, cfg, law=laws[scheme])
        sub = out / scheme
        sub.mkdir(exist_ok=True)
        pngs = figures.response(r, sub)
        summary[scheme] = {k: r[k] for k in ("final_error_external_m", "final_error_onboard_m", "saturated_s",
                                             "max_wheel_tracking_error_rad", "time_law")}
        summary[scheme]["figures"] = [str(p) for p in pngs]
        print(f"{scheme:<10}{r['time_law']:>10}{r['final_error_external_m'] * 100:>18.2f}{r['final_error_onboard_m'] * 100:>15.2f}"
              f"{r['saturated_s']:>15.2f}   {r['max_wheel_tracking_error_rad'][0]:.3f}, "
              f"{r['max_wheel_tracking_error_rad'][1]:.3f}")
    print("\nThesis (Fig. 6-2): final localization error under 10 cm; the right wheel oscillates.")
    doc = {"schemes": summary, "report": str(out)}
    (out / "response.json").write_text(json.dumps(doc, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
    print(f"figures and response.json in {out}")
    return 0


def repeat(args) -> int:
    """Chapter 6.2.2: N repeats of (1 m, 1 m) in 5 s per scheme; the thesis's table, Fig. 6-3 and 6-4."""
    import warnings

    import numpy as np
    from tqdm import tqdm

    from rsb_experiments import repeat_experiment as rx

    from . import figures
    if args.runs < 2:
        raise ValueError(f"--runs must be >= 2 (a distribution needs two runs), got {args.runs}")
    from rsb_common import time_law
    laws = {scheme: _law(args, scheme) for scheme in _schemes(args)}   # bad input is refused before anything is written
    plant, errors = configured_plant(seed=args.seed)
    out = _report_dir(args, "repeat")
    results = {}
    for scheme, law in laws.items():
        factory = configured_controller(control_period=args.period)
        period = factory(barrel_id=1).control_period
        with tqdm(total=round((rx.DURATION + rx.SETTLE) / period), desc=f"{scheme:<9} {args.runs} runs",
                  unit="period", leave=False) as bar:
            r = rx.run_repeats(args.runs, errors, plant, controller=factory, scheme=scheme, law=law,
                               each_period=lambda _h, bar=bar: bar.update())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            st = rx.error_stats(r["true"], r["onboard"])
        st["saturated_s_mean"] = float(r["saturated_s"].mean())
        st["time_law"] = time_law.NAMES[law]
        results[scheme] = st
        err = {"external": r["true"][:, :2] - np.array(rx.TARGET), "onboard": r["onboard"][:, :2] - np.array(rx.TARGET)}
        figures.repeat(scheme, err, st, out)
    print(f"\n{args.runs} repeats of (1 m forward, 1 m left) in 5 s, seed {args.seed} (thesis chapter 6.2.2)\n")
    print("\n".join(_comparison_table(results, rx.THESIS)))
    primary = args.scheme or "revised"
    doc = {"scheme": primary, "runs": args.runs, "seed": args.seed,
           **{k: results[primary][k] for k in ("onboard", "external", "rho", "major_axis_deg", "final_heading_deg",
                                               "saturated_s_mean")},
           "comparison": {name: {**st, "scheme": name} for name, st in results.items()}, "thesis": rx.THESIS,
           "report": str(out)}
    (out / "repeat.json").write_text(json.dumps(doc, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
    print(f"\nfigures and repeat.json in {out}")
    return 0


def _comparison_table(results: dict, thesis: dict) -> list[str]:
    names = list(results)
    rows = [f"{'figure':<34}" + "".join(f"{n:>11}" for n in names) + f"{'thesis':>10}"]

    def row(label, get, fmt, th):
        return f"{label:<34}" + "".join(f"{fmt.format(get(results[n])):>11}" for n in names) + f"{th:>10}"
    for side in ("onboard", "external"):
        t = thesis[side]
        rows += [row(f"{side} error mean (cm)", lambda s, side=side: s[side]["mean_m"] * 100, "{:.2f}",
                     f"{t['mean_m'] * 100:.2f}"),
                 row(f"{side} error variance (cm^2)", lambda s, side=side: s[side]["var_m2"] * 1e4, "{:.2f}",
                     f"{t['var_m2'] * 1e4:.2f}"),
                 row(f"{side} Gamma shape r", lambda s, side=side: s[side]["gamma_shape"], "{:.2f}",
                     f"{t['gamma_shape']:.2f}")]
    rows += [row("correlation rho (external x, y)", lambda s: s["rho"], "{:.3f}", f"{thesis['rho']:.2f}"),
             row("major axis (deg)", lambda s: s["major_axis_deg"], "{:.1f}", f"{thesis['major_axis_deg']:.1f}"),
             row("final heading of the path (deg)", lambda s: s["final_heading_deg"], "{:.1f}",
                 f"{thesis['final_heading_deg']:.1f}"),
             row("H-bridge saturated per run (s)", lambda s: s["saturated_s_mean"], "{:.2f}", "-"),
             row("time law", lambda s: s["time_law"], "{}", "cubic")]
    return rows


def rootlocus(args) -> int:
    from rsb_sim import root_locus

    plant, _ = configured_plant()
    fitted = root_locus.identify(plant)
    rep = root_locus.report(fitted)
    th = rep["thesis"]
    print("Root locus of the linearized wheel loop (thesis 4.4.2, Fig. 4-15), parameters identified "
          "from the thesis landmarks\n")
    print(f"{'landmark':<34}{'ours':>12}{'thesis':>10}{'error':>9}")
    rows = [("Kp=0 pole A", rep["kp0_poles"][0][0], th["kp0_poles"][0][0]),
            ("Kp=0 pole B", rep["kp0_poles"][1][0], th["kp0_poles"][1][0])]
    for i, (b, tb) in enumerate(zip(rep["breakaways"], th["breakaways"], strict=False), 1):
        rows += [(f"breakaway {i}: gain Kp", b["kp"], tb["kp"]), (f"breakaway {i}: pole s (1/s)", b["s"], tb["s"])]
    for name, ours, thesis in rows:
        print(f"{name:<34}{ours:>12.3f}{thesis:>10.2f}{(ours / thesis - 1) * 100:>8.2f}%")
    print(f"{'Kp=0 poles C, D':<34}{rep['kp0_poles'][2][0]:>6.2f}, {rep['kp0_poles'][3][0]:.2f}"
          f"{'-0.2, -0.2':>14}   (exactly 0 at Kp = 0; the thesis reads them off the plot)")
    print("\nparameter                              fitted     configured (sim.yaml)")
    configured = root_locus.report(plant)["parameters"]
    for k, v in rep["parameters"].items():
        print(f"  {k:<34}{v:>10.4g}   {configured[k]:>10.4g}")
    ctl = configured_controller()(barrel_id=1)
    sampled = {form: root_locus.sampled_poles(plant, ctl.kp, ctl.ki, ctl.kd, ctl.control_period, form)
               for form in ("per_cycle", "per_second")}
    print(f"\nSampled PID loop at the thesis's {ctl.control_period} s cycle, Kp {ctl.kp}, Ki {ctl.ki}, Kd {ctl.kd} "
          "(largest |z|; >= 1 is unstable):")
    for form, modes in sampled.items():
        cells = ", ".join(f"{mode} |z| {v['max_abs_z']:.3f}, fastest pair "
                          f"{max(v['poles'], key=lambda q: abs(q[1]))[0]:.1f} +- {abs(max(v['poles'], key=lambda q: abs(q[1]))[1]):.1f}j"
                          for mode, v in modes.items())
        used = "  <- barrel.yaml" if form == ctl.pid_form else ""
        print(f"  {form:<11} {cells}{used}")
    if args.json:
        doc = {k: rep[k] for k in ("kp0_poles", "breakaways", "parameters", "thesis")}
        doc["sampled_pid"] = sampled
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"\nJSON written to {args.json}")
    return 0


def _stats_table(stats: dict, thesis: dict) -> list[str]:
    rows = [f"{'figure':<38}{'ours':>10}{'thesis':>10}"]
    for side in ("onboard", "external"):
        o, t = stats[side], thesis[side]
        rows += [f"{side + ' error mean (cm)':<38}{o['mean_m'] * 100:>10.2f}{t['mean_m'] * 100:>10.2f}",
                 f"{side + ' error variance (cm^2)':<38}{o['var_m2'] * 1e4:>10.2f}{t['var_m2'] * 1e4:>10.2f}",
                 f"{side + ' Gamma shape r':<38}{o['gamma_shape']:>10.2f}{t['gamma_shape']:>10.2f}"]
    rows += [f"{'correlation rho (external x, y)':<38}{stats['rho']:>10.3f}{thesis['rho']:>10.2f}",
             f"{'major axis (deg)':<38}{stats['major_axis_deg']:>10.1f}{thesis['major_axis_deg']:>10.1f}",
             f"{'final heading of the path (deg)':<38}{stats['final_heading_deg']:>10.1f}"
             f"{thesis['final_heading_deg']:>10.1f}"]
    return rows


def odometry(args) -> int:
    """Calibrate backlash and the odometry error sources against the thesis's 100 repeated moves (6.2.2)."""
    from rsb_experiments import repeat_experiment as rx

    plant, errors = configured_plant()
    print("Calibrating backlash and odometry error sources against the thesis's 100 repeats of (1 m, 1 m) in 5 s "
          "(chapter 6.2.2) ...", flush=True)
    p, e, rep = rx.calibrate(params=plant, start=errors, coulomb_max=args.coulomb_max)   # from sim.yaml's robot
    print(f"\n{rep['evaluations']} evaluations of 100 runs each\n")
    print(f"{'source':<24}{'fitted':>10}   configured (sim.yaml)")
    for where, name, *_ in rx.CALIBRATED:
        configured = getattr(plant if where == "plant" else errors, name)
        print(f"  {name:<22}{rep['sources'][name]:>10.4f}   {configured:.4f}")
    print()
    print("\n".join(_stats_table(rep["stats"], rx.THESIS)))
    if args.json:
        Path(args.json).write_text(json.dumps({"sources": rep["sources"], "stats": rep["stats"], "thesis": rx.THESIS,
                                               "evaluations": rep["evaluations"]}, indent=1))
        print(f"\nJSON written to {args.json}")
    return 0


EXPERIMENTS = {"rootlocus": rootlocus, "odometry": odometry, "response": response, "repeat": repeat}
