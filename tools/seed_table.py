#!/usr/bin/env python3
"""The issue-6 measurements over synthetic seeds, as one table: Stage I/II recovery and Table 1.

For each seed: `corpus synth --no-video` (4 × 90 s, stories 1–3 train, 4 test) into OUT/seedS (kept
between runs: an existing corpus or model is reused), `analyze`, `evaluate` (100 trials), then prints
per seed the chosen M's against the planted counts with the adjusted Rand indices, and ε_n / ε_m / ε_e
of every method with Γgp's label agreement and the degraded-oracle rows, plus the planted per-frame
ceiling of tools/planted_bayes.py, and last each seed's check of the issue-6 goals as the issue
words them, with Γgp's expected motion against the baselines' beside them (also written to
`--goals-json PATH`). Extra arguments after `--` go to `evaluate` (for example
`-- --label-decoding sampled`). `--coupling C` generates speakers whose joint patterns put C on their
primary prosody pattern instead of the default 0.7 (`corpus synth --coupling`), in OUT/cCseedS.

    python3 tools/seed_table.py [--bin target/release/headgesture] [--out /tmp/seeds] [--seeds 1-6]
        [--coupling C] [--m-rule alpha_knee|crossing] [--goals-json PATH] [-- ARGS]

Standard library only; needs the release binary (`cargo build --release`, or `scripts/run` once).
"""
import argparse
import json
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent


def seeds(spec):
    out = []
    for part in spec.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += range(int(a), int(b) + 1)
        else:
            out.append(int(part))
    return out


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stderr.strip()}")
    return r.stdout


def fmt(m):
    return f"{m['eps_n'][0]:.3f} / {m['eps_m'][0]:.3f} / {m['eps_e'][0]:.2f}°"


MEASURES = ("eps_n", "eps_m", "eps_e")


def goals(an, ev):
    """The issue-6 goals of one synthetic speaker, each as {goal, measured, met, counted}.

    Counted (the goals as the issue words them): Stage I gesture ARI >= 0.8, the suggested gesture and
    prosody M within +-1 of the planted counts, and Γgp's Table 1 row (the §4 synthesis, mean over the
    trials) below each of the IOHMM's, random segments' and the mean pose's on each measure. Reported
    beside them, not counted: Γgp's expected motion against the IOHMM's and the mean pose's on ε_m and
    ε_e, where it exists (evaluate of stop 26 on). Lower is better on every measure; a tie is not a win.
    """
    out = []
    r = an.get("recovery")
    if r:
        out.append({"goal": "Stage I gesture ARI >= 0.8", "measured": round(r["gesture_ari"], 3),
                    "met": r["gesture_ari"] >= 0.8, "counted": True})
        for i, stream in enumerate(("gesture", "prosody")):
            chosen, planted = r["chosen"][i], r["planted"][i]
            out.append({"goal": f"suggested {stream} M = planted {planted} +- 1", "measured": chosen,
                        "met": abs(chosen - planted) <= 1, "counted": True})

    def beats(row, other, m, counted):
        a, b = ev[row][m][0], ev[other][m][0]
        return {"goal": f"{row} < {other} on {m}", "measured": [round(a, 4), round(b, 4)], "met": a < b,
                "counted": counted}

    for m in MEASURES:
        for other in ("iohmm", "random_segments", "mean_pose"):
            out.append(beats("gamma_gp", other, m, True))
    if "gamma_gp_expected" in ev and "iohmm_expected" in ev:
        for m in MEASURES[1:]:
            for other in ("iohmm_expected", "mean_pose"):
                out.append(beats("gamma_gp_expected", other, m, False))
    return out


def beyond_the_goals(a, checked):
    """What of this run lies outside the goals' speaker (seed 1, default coupling, rule and evaluation)."""
    parts = []
    seeds_beyond = checked if a.coupling is not None else [s for s in checked if s != 1]
    if seeds_beyond:
        parts.append(f"seeds {', '.join(map(str, seeds_beyond))}")
    if a.coupling is not None:
        parts.append(f"coupling {a.coupling}")
    if a.m_rule != "alpha_knee":
        parts.append(f"--m-rule {a.m_rule}")
    if a.evaluate_args:
        parts.append(f"evaluate {' '.join(a.evaluate_args)}")
    return "; ".join(parts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=str(HERE.parent / "target/release/headgesture"))
    ap.add_argument("--out", default="/tmp/seeds")
    ap.add_argument("--seeds", default="1-6")
    ap.add_argument("--coupling", type=float, default=None)
    # The model and analysis are cached per rule, so tables made by both rules never mix.
    ap.add_argument("--m-rule", default="alpha_knee", choices=["alpha_knee", "crossing"])
    ap.add_argument("--goals-json", default=None, help="also write each seed's goal check here, as JSON")
    ap.add_argument("evaluate_args", nargs="*")
    a = ap.parse_args()
    hg = a.bin
    if not pathlib.Path(hg).exists():
        sys.exit(f"{hg}: no such binary (cargo build --release)")
    rows = []
    for s in seeds(a.seeds):
        tag = "" if a.coupling is None else f"c{a.coupling!r}"
        d = pathlib.Path(a.out) / f"{tag}seed{s}"
        corpus, model = d / "corpus.json", d / f"model.{a.m_rule}.json"
        analysis = d / f"analyze.{a.m_rule}.json"
        if not corpus.exists():
            # --force: an interrupted run leaves the folder without its corpus.json (written last).
            synth = [hg, "corpus", "synth", "--out", d, "--no-video", "--seed", str(s), "--force"]
            if a.coupling is not None:
                synth += ["--coupling", str(a.coupling)]
            run(synth)
        if not model.exists() or not analysis.exists():
            an = json.loads(run([hg, "analyze", "--corpus", corpus, "--out", model, "--m-rule", a.m_rule,
                                 "--json"]))
            analysis.write_text(json.dumps(an))
        an = json.loads(analysis.read_text())
        ev = json.loads(run([hg, "evaluate", "--model", model, "--corpus", corpus, "--json"] + a.evaluate_args))
        ceiling = json.loads(run([sys.executable, HERE / "planted_bayes.py", d]))
        rows.append((s, an, ev, ceiling))

    print("| seed | chosen M [g, p, j] (planted) | ARI g / p / j | analyze s |")
    print("|---|---|---|---|")
    for s, an, _, _ in rows:
        r = an["recovery"]
        print(f"| {s} | {an['chosen']} ({r['planted']}) | {r['gesture_ari']:.2f} / {r['prosody_ari']:.2f} / "
              f"{r['joint_ari']:.2f} | {an['elapsed_s']:.1f} |")
    print()
    print("| seed | Γgp | IOHMM | random segments | mean pose | oracle labels | agreement Γgp / IOHMM / majority | planted ceiling |")
    print("|---|---|---|---|---|---|---|---|")
    for s, _, ev, c in rows:
        la = ev["label_agreement"]
        print(f"| {s} | {fmt(ev['gamma_gp'])} | {fmt(ev['iohmm'])} | {fmt(ev['random_segments'])} | "
              f"{fmt(ev['mean_pose'])} | {fmt(ev['oracle_labels'])} | {la['gamma_gp']:.2f} / {la['iohmm']:.2f} / "
              f"{la['majority']:.2f} | {c['argmax_p_g_given_p']:.2f} |")
    if any(ev.get("oracle_degraded") for _, _, ev, _ in rows):
        print()
        print("| seed | degraded oracle: agreement → ε_n / ε_m / ε_e |")
        print("|---|---|")
        for s, _, ev, _ in rows:
            cells = "; ".join(f"{o['agreement'][0]:.2f} → {fmt(o['scores'])}" for o in ev.get("oracle_degraded", []))
            print(f"| {s} | {cells} |")
    print()
    # The goals name the default speaker (seed 1, default analysis and evaluation); others are checked
    # against them all the same, and the heading says so.
    beyond = beyond_the_goals(a, [s for s, *_ in rows])
    if beyond:
        print(f"The issue-6 goals name seed 1 with the defaults; these checks also cover {beyond}.")
        print()
    print("| seed | goal | measured | met |")
    print("|---|---|---|---|")
    checks = {}
    for s, an, ev, _ in rows:
        checks[s] = goals(an, ev)
        for g in checks[s]:
            tag = "" if g["counted"] else " (reported)"
            print(f"| {s} | {g['goal']}{tag} | {g['measured']} | {'yes' if g['met'] else '**no**'} |")
    for s, gs in checks.items():
        counted = [g for g in gs if g["counted"]]
        print(f"seed {s}: {sum(g['met'] for g in counted)} of {len(counted)} goals met")
    if a.goals_json:
        pathlib.Path(a.goals_json).write_text(json.dumps({str(s): gs for s, gs in checks.items()}, indent=1))


if __name__ == "__main__":
    main()
