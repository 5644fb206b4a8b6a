"""The ``ckc-fmu`` command line: one console script, one verb per task.

Exit status: 0 on success; 2 on bad input (one-line message, no traceback); 1 when a run
fails after writing what was recorded.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .commands import VERB_MODULES
from .core.errors import ConfigurationError, InputError, ParameterError, RunError


class _Formatter(argparse.HelpFormatter):
    """argparse's help, wrapped at spaces only: an example such as -16.95+61.83j,-16.95-61.83j
    is never split at a minus sign (it would read as two arguments when copied)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        import textwrap

        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False, break_long_words=False)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # argparse's own errors: status 2, one line
        self.exit(2, f"{self.prog}: error: {_suggest(message)}\n")


def _suggest(message: str) -> str:
    """argparse's "invalid choice: 'rn' (choose from 'build', 'run', ...)" with the closest
    choice offered first: "invalid choice: 'rn' (did you mean 'run'?); choose from ..."."""
    import re

    from .cosim.scenario import did_you_mean

    m = re.match(r"(.*invalid choice: '([^']*)') \(choose from (.*)\)$", message, re.S)
    if not m:
        return message
    hint = did_you_mean(m.group(2), re.findall(r"'([^']*)'", m.group(3)))
    return f"{m.group(1)}{hint}; choose from {m.group(3)}" if hint else message


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every verb's sub-parser, or with ``verb`` (a verb's exact name,
    e.g. "run") only that one, its module alone imported: a command's start-up does not import
    the fourteen other verbs' modules. Any other ``verb`` (None, an option, a typo) gets the whole
    parser, so that help and "invalid choice" name every verb."""
    ap = _Parser(prog="ckc-fmu", description="FMI co-simulation of the two-DOF closed-kinematic-chain "
                                             "manipulator of the 1987 NASA/CUA report.")
    ap.add_argument("--version", action="version", version=f"ckc-fmu {__version__}")
    sub = ap.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    sub.required = True
    by_verb = {name.replace("_", "-"): name for name in VERB_MODULES}  # the verbs are the modules' names
    for name in ((by_verb[verb],) if verb in by_verb else VERB_MODULES):
        importlib.import_module(f".commands.{name}", __package__).register(sub)
    return ap


def join_negative_values(ap: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--poles -16.95+61.83j,...`` as ``--poles=-16.95+61.83j,...``: argparse reads a value that
    starts with '-' as an option unless it is one plain negative number, so a list of them (or a
    complex pole) after an option of the verb that takes a value is joined to it. Tokens after
    ``--`` and those of options without a value are left as they are."""
    import re

    sub = next((a for a in ap._actions if isinstance(a, argparse._SubParsersAction)), None)
    if sub is None or not argv or argv[0] not in sub.choices:
        return list(argv)
    options = sub.choices[argv[0]]._option_string_actions
    out, i = [argv[0]], 1
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            return out + list(argv[i:])
        action = options.get(tok)
        if (action is not None and action.nargs in (None, 1, "?") and i + 1 < len(argv)
                and re.match(r"-\.?\d", argv[i + 1])):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _refuse_unknown(ap: argparse.ArgumentParser, verb: str, extra: list[str]) -> None:
    """Arguments the verb does not know: the verb's own one-line error (status 2), with the
    closest of its options offered for each mistyped one ("--stpo" -> "--stop")."""
    from .cosim.scenario import did_you_mean

    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction)).choices[verb]
    options = [o for o in sub._option_string_actions if o.startswith("--")]
    hints = [did_you_mean(tok.split("=", 1)[0], options).strip() for tok in extra if tok.startswith("--")]
    sub.error("unrecognized arguments: " + " ".join(extra) + "".join(f" {h}" for h in hints if h))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = build_parser(argv[0] if argv else None)
    args, extra = ap.parse_known_args(join_negative_values(ap, argv))
    if extra:
        _refuse_unknown(ap, args.verb, extra)
    try:
        return int(args.func(args) or 0)
    except (InputError, ConfigurationError, ParameterError) as exc:
        print(f"ckc-fmu {args.verb}: error: {exc}", file=sys.stderr)
        return 2
    except RunError as exc:
        print(f"ckc-fmu {args.verb}: run failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        from .cosim.interrupt import Reported

        if not isinstance(exc, Reported):  # (a run or a sweep has said what it kept)
            print(f"ckc-fmu {args.verb}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left (ckc-fmu design | head): no traceback, nothing more written
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # as a shell reports a process that SIGPIPE ended


if __name__ == "__main__":
    sys.exit(main())
