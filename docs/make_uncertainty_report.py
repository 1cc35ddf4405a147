"""Produce docs/uncertainty.md: the error model, and its calibration against the mock Raven II.

Runs ``suture_trials --inject-errors`` twice on the paper's case, nominal and ``--robust``
(the same seed, so both see the same tissue measurements, grasps and joint errors), analyses
both, replays ``--replay`` trials per side through the kinematics without ROS, and writes the
page with its figures. Needs the installed environment (``. ./env.sh``) and a ROS_DOMAIN_ID of
its own. suture_trials runs a trial that failed for a transient reason once more and goes on
after a failure: the page lists every retried or failed trial (from each run's
``run_report.md``, which also names a trial cut short by a signal) and every trial or bag
the analysis skipped. A run that refuses to start (``OUT/nominal`` exists: use ``--reuse`` or
another ``--out``) stops the script. A mock trial takes about half a minute, so 32 per side
take over half an hour.

Usage: python docs/make_uncertainty_report.py [--trials 32] [--replay 32] [--seed 1]
       [--out trials/uncertainty] [--reuse] [--page docs/uncertainty.md]
       [--other-seeds 2 3 4 5]
"""

from __future__ import annotations

import argparse
import math
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from suture_planner.apps.trials.analyze import (
    AnalysisError,
    analyze,
    calibration_of,
    read_trials,
)
from suture_planner.apps.trials.calibration import Calibration, calibrate, plot_spread
from suture_planner.apps.trials.replay_calibration import replay_trial
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.model import PARAMETER_NAMES
from suture_planner.ros.command_line import EXIT_USAGE

ROOT = Path(__file__).resolve().parents[1]
RUNS = (("nominal", []), ("robust", ["--robust"]))


def run_trials(trials: int, out: Path, seed: int, reuse: bool) -> dict[str, list[Path]]:
    """Record both runs (or reuse recorded ones); returns the bags of each."""
    bags = {}
    for label, flags in RUNS:
        directory = out / label
        if not (reuse and any(directory.glob("trial_*"))):
            print(f"{label}: {trials} mock trials into {directory}", flush=True)
            # suture_trials runs a trial that failed for a transient reason once more and goes
            # on after a failure; its run_report.md lists every trial's outcome (run_outcomes).
            status = subprocess.run(["suture_trials", "--trials", str(trials), "--inject-errors",
                                     "--seed", str(seed), "--no-analysis", "--out",
                                     str(directory), *flags], check=False).returncode
            if status == EXIT_USAGE:  # (an interrupted run ends 0: its report says so)
                raise SystemExit(f"suture_trials {label} refused to start (exit status "
                                 f"{status}); nothing analysed")
        bags[label] = sorted(directory.glob("trial_*"))
    return bags


def run_outcomes(directory: Path) -> list[str]:
    """What run_report.md of a recorded run says: its summary line, then every trial that was
    retried or did not complete, with the reasons."""
    report = directory / "run_report.md"
    if not report.exists():
        return [f"no run report in {directory.name}/ (the run was cut short)"]
    lines = [line.removeprefix("- ") for line in report.read_text().splitlines()]
    unusual = [line for line in lines if line.startswith("trial ")
               and not line.endswith(": completed")]
    summary = [line.removeprefix("suture_trials: ") for line in lines
               if line.startswith("suture_trials:")]
    return [*summary, *unusual]


def calibrate_run(label: str, bags: list[Path]) -> tuple[Calibration | None, list[str]]:
    """The calibration of one recorded run (None if no trial could be measured)."""
    records, skipped = [], []
    for bag in bags:
        try:
            found, missed = read_trials(bag)
        except AnalysisError as error:  # an unreadable bag is listed, the others analysed
            found, missed = [], [str(error)]
        records += found
        skipped += missed
    try:
        analysis = analyze(records, skipped)
    except AnalysisError as error:
        return None, [*skipped, str(error)]
    calibration = calibration_of(analysis, label)
    costs = [float(r.response.cost) for r in records]
    calibration = Calibration(**{**calibration.__dict__, "mean_cost": float(np.mean(costs))})
    return calibration, list(analysis.skipped)


def replay_run(label: str, robust: bool, trials: int, seed: int) -> Calibration:
    """The calibration of trials replayed through the kinematics, without ROS."""
    replayed = [replay_trial(k, seed, robust, ErrorModel()) for k in range(trials)]
    return calibrate(label, [r.predicted for r in replayed], [r.measured for r in replayed],
                     [r.margins for r in replayed], [r.cost for r in replayed])


def _ratio_band(trials: int) -> tuple[float, float]:
    """The 95 % range of measured/predicted std over ``trials`` Gaussian samples when the
    predicted std is right (sample std, ddof = 1: a chi distribution with trials - 1 dof)."""
    dof = trials - 1
    return tuple(math.sqrt(chi2.ppf(q, dof) / dof) for q in (0.025, 0.975))


def _agreement(c: Calibration) -> list[str]:
    """How one run's measurement compares with its prediction, against the sampling error."""
    ratio = c.measured_std / c.predicted_std
    outside = [f"{n} ({r:.2f})" for n, r in zip(PARAMETER_NAMES, ratio, strict=True)
               if not 0.7 <= r <= 1.4]
    low, high = _ratio_band(c.trials)
    off_band = [n for n, r in zip(PARAMETER_NAMES, ratio, strict=True) if not low <= r <= high]
    lines = [f"* {c.label}: measured std within a factor [0.7, 1.4] of the predicted for "
             f"{6 - len(outside)} of 6 parameters"
             + (f"; outside: {', '.join(outside)}" if outside else "")
             + f" (ratios {min(ratio):.2f} to {max(ratio):.2f}; with {c.trials} trials a right "
             f"prediction gives a ratio in [{low:.2f}, {high:.2f}] 95 % of the time"
             + (f", outside it: {', '.join(off_band)})" if off_band else ")")]
    p = c.predicted_success
    error = math.sqrt(p * (1.0 - p) / c.trials)
    gap = c.measured_success - p
    within = ("within" if abs(gap) <= 2.0 * error else "NOT within")
    lines.append(f"* {c.label}: P(success) predicted {p:.3f}, measured "
                 f"{c.measured_success:.3f} of {c.trials} trials ({gap:+.3f}; the binomial "
                 f"standard error at the predicted rate is {error:.3f}: {within} two of them)")
    return lines


def other_seeds_section(seeds: list[int], trials: int) -> list[str]:
    """Std ratios of nominal replays with other seeds: how far one seed's ratios scatter."""
    names = " | ".join(PARAMETER_NAMES)
    lines = [f"### Replayed with other seeds (nominal, {trials} trials each)", "",
             "The std ratios of one set of draws scatter about 1 even when the prediction is",
             "right; these replays of other seeds show by how much.", "",
             f"| seed | {names} | P(success) predicted | measured |",
             "|---" * 9 + "|"]
    for seed in seeds:
        c = replay_run("nominal", False, trials, seed)
        ratios = " | ".join(f"{r:.2f}" for r in c.measured_std / c.predicted_std)
        lines.append(f"| {seed} | {ratios} | {c.predicted_success:.3f} | "
                     f"{c.measured_success:.3f} |")
    return [*lines, ""]


def _checks(nominal: Calibration, robust: Calibration) -> list[str]:
    lines = [*_agreement(nominal), *_agreement(robust)]
    v_nominal = nominal.measured_violation["grasp_switching"]
    v_robust = robust.measured_violation["grasp_switching"]
    met = (not math.isnan(v_nominal) and not math.isnan(v_robust)
           and v_robust <= 0.25 * v_nominal)
    lines.append(f"* `grasp_switching` violation rate: nominal {v_nominal:.3f}, robust "
                 f"{v_robust:.3f} (target: robust <= 1/4 of nominal: "
                 f"{'met' if met else 'NOT met'})")
    increase = robust.mean_cost - nominal.mean_cost
    lines.append(f"* what it costs: mean planned cost {nominal.mean_cost:.4f} (nominal) against "
                 f"{robust.mean_cost:.4f} (robust), {increase:+.4f} "
                 f"({100.0 * increase / nominal.mean_cost:+.1f} %)")
    return lines


def _defaults_table() -> list[str]:
    model = ErrorModel()
    rows = ["| source | field | default | unit |", "|---|---|---|---|"]
    units = {"tissue_angle_std": "rad", "wound_rotation_std": "rad", "grasp_angle_std": "rad",
             "joint_offset_std": "rad (ins: m)", "joint_noise_std": "rad (ins: m)"}
    for name, value in model.as_dict().items():
        source = ("robot (mock driver)" if name.startswith("joint_") else
                  "needle in the jaw" if name.startswith("grasp") else "tissue measurement")
        shown = ", ".join(f"{v:g}" for v in value) if isinstance(value, list) else f"{value:.4g}"
        rows.append(f"| {source} | `{name}` | {shown} | {units.get(name, 'mm')} |")
    return rows


def _section(title: str, intro: list[str], pair: list[Calibration] | None,
             figure: str | None, outcomes: dict[str, list[str]] | None = None) -> list[str]:
    """One calibration's subsection; ``outcomes``: how each recorded run's trials ended."""
    lines = [f"### {title}", "", *intro, ""]
    for label, (summary, *unusual) in (outcomes or {}).items():
        lines += [f"* {label} run: {summary}", *(f"  * {line}" for line in unusual)]
    if outcomes:
        lines.append("")
    if pair is None:
        return [*lines, "No trial of this kind could be measured in this run.", ""]
    nominal, robust = pair
    lines += [*_checks(nominal, robust), "", nominal.to_markdown(), robust.to_markdown()]
    if figure:
        lines += [f"![predicted against measured spread, {title}]({figure})", ""]
    return lines


#: How the prediction is made (the page's second section).
PREDICTION_SECTION = [
    "## Prediction (`suture_planner/core/prediction.py`)",
    "",
    "* Monte Carlo: 10,000 seeded draws of every source, carried through the model on the",
    "  true tissue. The plan was made on a measurement: the true tissue angle, entry-exit",
    "  distance and wound width differ by the draws, and the true wound frame is shifted",
    "  and turned in the suture plane, which moves the plan's centre seen from the tissue.",
    "* Grasp: the needle sits further out of the jaw (the tip leads) and is turned about the",
    "  grasp point; the robot still turns the grasp about the planned centre, so the tip",
    "  traces a circle about that centre of radius `|tip' - C|`.",
    "* `s_n` is predicted signed: the x of the needle's own centre (+ toward the entry side)",
    "  averaged over the passage through the tissue, as the trials measure it. Its std is",
    "  that of the signed offset: for a plan on the symmetry line the folded `|s0|` has",
    "  `sqrt(1 - 2/pi)` = 0.60 of that std and a mean of `sqrt(2/pi)` = 0.80 of it, not 0.",
    "* Robot: the joint errors (offset and noise, combined) are mapped to an equivalent",
    "  centre shift and turn of the needle by linearising the Raven II forward kinematics",
    "  at the plan's driver grasp pose half-way through the drive (inverse kinematics at",
    "  the default work cell, right arm driving; `suture_planner/core/robot_error.py`).",
    "  Only the driving arm matters for the measured parameters: the tip enters and leaves",
    "  the tissue before the hand-off. One linearisation point is a choice: the offsets are",
    "  a few mrad and the robot part is a fraction of the total spread. A wound's stitches",
    "  are linearised each at its own driving arm and joints (next section).",
    "* The hand-off happens at the planned rotation (tip out by `l_ins`, docs/trajectory.md),",
    "  so `grasp_switching` is judged on the tail side: the needle length outside the tissue",
    "  behind the entry point at hand-off must be `>= l_ins` (nominally `2 l_g - l_ins`).",
    "* First order beside it: central differences of the same map in each standardised",
    "  error; std per output, `Phi(margin / std)` per constraint, their product as",
    "  P(success). `test_prediction.py` checks that both agree where the model is smooth.",
    "",
]


#: Whole wounds: what is shared between stitches (the page's third section).
WOUND_SECTION = [
    "## Whole wounds (`suture_planner/core/wound_prediction.py`)",
    "",
    "A wound plan (docs/wound.md) is predicted jointly: the stitches are drawn together, the",
    "errors a closure shares drawn once per draw. The tissue measurement (tissue angle,",
    "entry-exit distance, wound width, the wound frame's shift and turn) is shared by every",
    "stitch, since the wound is measured once; each arm's constant joint offsets are shared",
    "by the stitches that arm drives; the needle's seat in the jaw (grasped again for every",
    "stitch) and the joints' sensor noise are drawn per stitch. Each stitch's robot map is",
    "linearised at its own driving arm's joints half-way through its drive (from the wound",
    "planner's IK), with a fourth row: the shift of the bite (mid-point of entry and exit)",
    "along the wound line. P(every stitch succeeds) is the fraction of joint draws in which",
    "all stitches meet every constraint; on the straight example it is 0.26 where the",
    "product of the stitches' 0.56 would give 0.10, because they fail together. The spacing",
    "error of two neighbours is the difference of their bites' along-line shifts: an offset",
    "shared by two stitches of one arm at nearby poses cancels, the noise does not (0.036 mm",
    "per pair on the straight example, all stitches driven by the left arm). A wound",
    "estimated from a point cloud passes its estimate's std (`TissueUncertainty`: tissue",
    "angle, wound width, line rms), which replace the model's tissue terms.",
    "`suture-plan --wound FILE --robust --min-success P [--whole-wound]` and PlanWound",
    "`robust`, `min_success`, `whole_wound` pick the needle and each stitch's centre of",
    "least expected cost such that every stitch (or the wound) reaches P",
    "(`suture_planner/core/wound_robust.py`).",
    "",
]


#: What the prediction and the calibration do not cover (the page's last section).
LIMITS_SECTION = [
    "## Limits",
    "",
    "* The clearances at bite and extraction keep the needle's tail on the tip's circle and",
    "  ignore the approach: they are approximate (they have margins of several mm in the",
    "  paper's case). A tip that leads the plan enters during the approach; the model",
    "  follows that entry, but the measured angles then differ by up to ~0.03 rad",
    "  (`test/suture_planner/apps/trials/test_calibration.py`).",
    "* The first-order P(success) multiplies the constraints' probabilities (independence).",
    "* Whole wounds: the calibration above is of single stitches;",
    "  `bench/wound_calibration_bench.py` compares a wound's prediction with mock trials",
    "  (docs/wound.md, Calibration).",
    "  A shared wound-frame shift is applied in each stitch's own frame, which is exact for a",
    "  straight wound and approximate for a curved one.",
    "* The trials re-plan on every measurement, while a prediction holds one plan fixed;",
    "  the calibration above compares the two as the issue asks.",
    "* Mock trials take about half a minute each; on a loaded machine the recorder can fall",
    "  behind and trials time out. suture_trials runs such a trial once more, and each run's",
    "  line above says how many trials completed, were retried and failed, and why.",
    "",
]


def page(sections: list[list[str]], command: str, reused: bool, seed: int,
         skipped: list[str]) -> str:
    """The page; ``command``: the one that records and writes it (``reused``: the page was
    made again from the bags that command recorded)."""
    again = ("; the mock trials were recorded by that command and this page was made again "
             "from their bags with `--reuse`" if reused else "")
    text = [
        "# Uncertainty: predicted spread, P(success) and the robust choice",
        "",
        f"Produced by `{command}` (seed {seed}){again}; do not edit by hand.",
        "",
        "The paper's optimum lies on a constraint: for the paper's case the Ethicon CTX is placed",
        "with `l_g = l_ins` (`grasp_switching` active), so about half of all real stitches would",
        "leave less than `l_ins` of needle outside the tissue at the hand-off. Every plan has a",
        "prediction under an error model, and `plan(..., robust=True, min_success=0.95)`",
        "(`suture-plan --robust [--min-success P]`, PlanSuture `robust`, `min_success`) picks",
        "the needle and centre of least expected cost whose P(success) reaches `min_success`,",
        "or the most probable one, saying so.",
        "",
        "## Error model (`suture_planner/core/error_model.py`, `config/error_model.yaml`)",
        "",
        "Zero-mean Gaussian errors with these standard deviations. The robot part is what the",
        "mock driver injects (`raven_bridge/robot/joint_errors.py`, the one source of those",
        "numbers); the tissue and grasp parts are this package's assumptions, not measurements.",
        "",
        *_defaults_table(),
        "",
        *PREDICTION_SECTION,
        *WOUND_SECTION,
        "## Calibration",
        "",
        "Nominal against robust plans, each trial on a perturbed measurement of the true",
        "tissue with the needle seated by a drawn slide and turn. Measured std uses ddof = 1.",
        "The tables centre the predicted std on the plan's own parameters: a recorded",
        "PlanSuture response carries the predicted std and P(success), not the Monte Carlo",
        "mean (`suture-plan --json` has that as `predicted_mean`), which can differ: a needle",
        "seated further out of the jaw enters earlier, so the mean `e_in` lies below the",
        "planned one.",
        "Trial k of both runs sees the same draws (tissue, grasp and the mock driver's joint",
        "offsets), so the two runs' std ratios are not independent: a set of draws that",
        "spreads less than its distribution lowers the ratios of both.",
        "",
        "The `s_n` rows compare one quantity on both sides, signed: the planned centre `s0`",
        "with the predicted std of the signed offset, against the measured x of the needle",
        "centre in the true wound frame averaged over the passage (mm, + toward the entry",
        "side; `suture_planner/apps/trials/calibration.py`, `compared_parameters`). Table I",
        "reports its magnitude, `|x|`, as the paper defines `s_n`.",
        "",
        *[line for section in sections for line in section],
        "Measured violation rates are of what the recorded motion shows (the entry/exit on",
        "the tissue, the hand-off length on the tail side, the clearances); the others are not",
        "measured. Trials skipped by the analysis: " + ("; ".join(skipped) or "none") + ".",
        "",
        *LIMITS_SECTION,
    ]
    return "\n".join(text)


MOCK_INTRO = [
    "`suture_trials --inject-errors` and the same with `--robust`: the truth is recorded on",
    "`/trial/truth` and carried by `suture_analyze` (which writes the same tables as",
    "`calibration.md` for any run with predictions); the mock driver adds its joint offsets",
    "and noise as before.",
]
REPLAY_INTRO = [
    "The same draws, with each trial's mock driver's joint offsets and sensor noise of the",
    "same std, replayed through the Raven II kinematics without ROS",
    "(`suture_planner/apps/trials/replay_calibration.py`): IK of the driving arm along the",
    "plan, forward kinematics of the erroneous joints, the analysis' measurement. No",
    "tracking dynamics, latency or recording: where this section and the mock's agree, the",
    "mock's spread is that of the draws, not of its dynamics.",
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=32, help="mock trials per side (0: none)")
    parser.add_argument("--replay", type=int, default=32, help="replayed trials per side")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "trials" / "uncertainty")
    parser.add_argument("--page", type=Path, default=ROOT / "docs" / "uncertainty.md")
    parser.add_argument("--reuse", action="store_true", help="analyse runs already recorded")
    parser.add_argument("--other-seeds", type=int, nargs="*", default=[2, 3, 4, 5],
                        help="seeds of the nominal replays beside the calibration's seed")
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    command = shlex.join(["python", "docs/make_uncertainty_report.py",
                          *(a for a in argv if a != "--reuse")])
    images = args.page.parent / "img"
    images.mkdir(parents=True, exist_ok=True)
    sections, skipped = [], []
    if args.trials > 0:
        bags = run_trials(args.trials, args.out, args.seed, args.reuse)
        pair = []
        for label, _ in RUNS:
            calibration, missed = calibrate_run(label, bags[label])
            pair.append(calibration)
            skipped += [f"{label}: {note}" for note in missed]
        mock = None if None in pair else pair
        figure = images / "uncertainty_mock.png"
        if mock:
            plot_spread(mock, figure)
        outcomes = {label: run_outcomes(args.out / label) for label, _ in RUNS}
        sections.append(_section(f"Mock Raven II, {args.trials} trials per side", MOCK_INTRO,
                                 mock, f"img/{figure.name}" if mock else None, outcomes))
    if args.replay > 0:
        pair = [replay_run(label, bool(flags), args.replay, args.seed) for label, flags in RUNS]
        figure = images / "uncertainty_replay.png"
        plot_spread(pair, figure)
        sections.append(_section(f"Replayed through the kinematics, {args.replay} trials per "
                                 "side", REPLAY_INTRO, pair, f"img/{figure.name}"))
        sections.append(other_seeds_section(args.other_seeds, args.replay))
    args.page.write_text(page(sections, command, args.reuse, args.seed, skipped))
    print(f"wrote {args.page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
