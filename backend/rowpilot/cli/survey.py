"""The ``rowpilot survey`` commands: capture P1..P8 and A..D, and turn a survey into a field."""

from __future__ import annotations

import argparse
from datetime import UTC, datetime
from pathlib import Path

from rowpilot.field import FieldSettings
from rowpilot.field.io import save_field
from rowpilot.planning import plan_passes
from rowpilot.survey import LABEL_MEANING, LABELS, FixQuality, SurveyPoint, SurveyStore


def _store(args: argparse.Namespace) -> SurveyStore:
    return SurveyStore(Path(args.surveys))


def _survey_new(args: argparse.Namespace) -> int:
    settings = FieldSettings(working_width_m=args.working_width, first_turn=args.first_turn)
    _store(args).create(args.name, settings)
    print(f"created survey {args.name}; first point: P1 ({LABEL_MEANING['P1']})")
    return 0


def _survey_capture(args: argparse.Namespace) -> int:
    store = _store(args)
    survey = store.load(args.name)
    point = SurveyPoint(
        args.lat, args.lon, FixQuality(args.fix), args.samples, datetime.now(UTC).isoformat()
    )
    survey = survey.capture(args.label, point, force=args.force)
    store.save(survey)
    nxt = survey.next_label()
    tail = f"next: {nxt} ({LABEL_MEANING[nxt]})" if nxt else "survey complete"
    print(f"captured {args.label} at {args.lat:.9f}, {args.lon:.9f} ({args.fix}); {tail}")
    return 0


def _survey_remove(args: argparse.Namespace) -> int:
    store = _store(args)
    store.save(store.load(args.name).remove(args.label))
    print(f"removed {args.label} from survey {args.name}")
    return 0


def _survey_show(args: argparse.Namespace) -> int:
    survey = _store(args).load(args.name)
    print(f"survey: {survey.name}")
    for label in LABELS:
        p = survey.points.get(label)
        if p is None:
            print(f"  {label:<3} -            ({LABEL_MEANING[label]})")
        else:
            print(
                f"  {label:<3} {p.lat:.9f} {p.lon:.9f}  {p.fix.value}, {p.samples} samples, "
                f"σ {p.std_m * 100:.1f} cm"
            )
    missing = survey.missing()
    print("missing: " + (", ".join(missing) if missing else "none"))
    return 0


def _survey_list(args: argparse.Namespace) -> int:
    for name, broken in _store(args).listing():
        print(name if broken is None else f"{name}  (broken: {broken})")
    return 0


def _survey_delete(args: argparse.Namespace) -> int:
    _store(args).delete(args.name)
    print(f"deleted survey {args.name}")
    return 0


def _survey_to_field(args: argparse.Namespace) -> int:
    survey = _store(args).load(args.name)
    defn = survey.to_definition()
    dst = Path(args.out) if args.out else Path(args.fields) / survey.name
    field = save_field(defn, dst, overwrite=args.force)
    plan = plan_passes(field)
    print(
        f"wrote field {dst}: {len(plan.passes)} passes, working width {field.working_width_m:.3f} m"
    )
    return 0


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``survey`` group: new, capture, remove, delete, show, list, to-field."""
    survey = sub.add_parser("survey", help="surveys: captured P1..P8 and A..D").add_subparsers(
        dest="survey_command", required=True
    )
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--surveys", default="surveys", help="survey folder (default: surveys)")
    p = survey.add_parser("new", parents=[common], help="start a survey")
    p.add_argument("name")
    p.add_argument("--working-width", type=float, help="working width in m (default: A→B to C→D)")
    p.add_argument("--first-turn", choices=("left", "right"))
    p.set_defaults(func=_survey_new)
    p = survey.add_parser("capture", parents=[common], help="store a captured position")
    p.add_argument("name")
    p.add_argument("label", choices=LABELS)
    p.add_argument("lat", type=float)
    p.add_argument("lon", type=float)
    p.add_argument("--fix", default="rtk_fixed", choices=[f.value for f in FixQuality])
    p.add_argument("--samples", type=int, default=1, help="number of averaged samples")
    p.add_argument("--force", action="store_true", help="accept a fix worse than RTK fixed")
    p.set_defaults(func=_survey_capture)
    p = survey.add_parser("remove", parents=[common], help="delete a captured point")
    p.add_argument("name")
    p.add_argument("label", choices=LABELS)
    p.set_defaults(func=_survey_remove)
    p = survey.add_parser("delete", parents=[common], help="delete a survey (a broken one too)")
    p.add_argument("name")
    p.set_defaults(func=_survey_delete)
    p = survey.add_parser("show", parents=[common], help="list a survey's points")
    p.add_argument("name")
    p.set_defaults(func=_survey_show)
    p = survey.add_parser("list", parents=[common], help="list surveys")
    p.set_defaults(func=_survey_list)
    p = survey.add_parser("to-field", parents=[common], help="turn a complete survey into a field")
    p.add_argument("name")
    p.add_argument("--fields", default="fields", help="field folder root (default: fields)")
    p.add_argument("--out", help="destination (default: <fields>/<name>)")
    p.add_argument("--force", action="store_true", help="replace an existing field")
    p.set_defaults(func=_survey_to_field)
