"""The `remus-cosim` command line.

Each subcommand is a thin front over a function of the packages; the
function is imported only when its subcommand runs, so `--help` stays fast.
User mistakes exit with status 2 and a message, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module, function, help). The function takes the parsed
# argparse namespace and returns an exit status.
_NS = "remus_cosim."
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "build": (_NS + "fmus.kinds", "cli_build", "build every FMU (both kinds) into a folder"),
    "run": (_NS + "runner.run", "cli_run", "run a scenario; write results, metrics and plots"),
    "validate": (_NS + "runner.run", "cli_validate", "check a scenario file, list every problem"),
    "info": (_NS + "runner.run", "cli_info", "print an FMU's interface"),
    "export-ssp": (_NS + "runner.export", "cli_export_ssp", "write SSP 1.0 and OSP-IS files"),
    "plot": (_NS + "analysis.plots", "cli_plot", "draw the figures of a result folder"),
    "report": (_NS + "analysis.report", "cli_report", "one HTML page comparing result folders"),
    "campaign": (_NS + "runner.campaign", "cli_campaign",
                 "many runs: Monte Carlo, designs, sensitivity (local pool or Dask)"),
    "bench": (_NS + "runner.bench", "cli_bench", "measure speed, print ratios"),
}


FMU_KIND_HELP = ("which kind of the FMUs the FMU cache holds: native (C, needs nothing from the "
                 "host; the default) or python (pythonfmu); a model without a native build "
                 "here runs as python, said in one line")
FMU_DIR_HELP = ("folder with the FMUs the scenario names, relative to the current folder "
                "(default: the FMU cache, where the FMUs are built from this installation's "
                "sources when first needed; REMUS_COSIM_FMU_CACHE moves it)")


def _add_arguments(name: str, p: argparse.ArgumentParser) -> None:
    if name == "build":
        p.add_argument("--out", default="build/fmus", help="folder for the .fmu files")
        p.add_argument("--only", nargs="*", help="build only these FMUs (model names)")
        p.add_argument("--kind", choices=("native", "python", "both"), default="both",
                       help="which kinds to build (default both: <out>/native, <out>/python)")
        p.add_argument("--cc", default=None,
                       help="C compiler for the native kind (default: python -m ziglang cc; "
                            "another compiler builds linux64 only)")
        p.add_argument("--fmi", choices=("2", "3", "both"), default="both",
                       help="FMI versions of the native kind (default both; the FMI 3.0 FMUs "
                            "go to <out>/native-fmi3); the python kind is FMI 2.0 only")
        p.add_argument("--platforms", default="all",
                       help="native kind: comma-separated platforms, FMI 2.0 (linux64, win64, "
                            "darwin64) or FMI 3.0 (x86_64-linux, aarch64-linux, "
                            "x86_64-windows, x86_64-darwin, aarch64-darwin), each mapped to "
                            "the other version's folders, or all (the default); the python "
                            "kind is linux64 only")
        p.add_argument("--win64", action="store_true",
                       help="also ship pythonfmu's Windows runtime (untested; Linux only "
                            "by default)")
    elif name == "run":
        p.add_argument("scenario", nargs="?", default="paper_steering",
                       help="scenario TOML file, or the name of a shipped scenario "
                            "(default: paper_steering)")
        p.add_argument("--out", required=True, help="result folder")
        p.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
        p.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE",
                       help="override a parameter or start value (repeatable)")
        p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument("--force", action="store_true",
                       help="replace the run already in --out (its files are deleted first)")
    elif name == "validate":
        p.add_argument("scenario", help="scenario or campaign TOML file, or the name of a "
                                        "shipped scenario")
        p.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
        p.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE")
    elif name == "info":
        p.add_argument("fmu", help="an .fmu file or a model name in --fmu-dir")
        p.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
    elif name == "export-ssp":
        p.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
        p.add_argument("--out", required=True, help="the .ssp file to write")
        p.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
    elif name == "plot":
        p.add_argument("result_dir")
    elif name == "report":
        p.add_argument("result_dirs", nargs="+")
        p.add_argument("--out", default="report.html",
                       help="the HTML file to write (default: report.html in the current "
                            "folder)")
    elif name == "campaign":
        p.add_argument("campaign", help="campaign TOML file, or the name of a shipped campaign")
        p.add_argument("--out", required=True, help="result folder")
        p.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
        p.add_argument("--workers", type=int,
                       help="worker processes (default: the cores; with --scheduler local, "
                            "the LocalCluster's workers)")
        p.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on Dask: tcp://HOST:PORT or tls://HOST:PORT of a running "
                            "scheduler, or 'local' for a LocalCluster")
        p.add_argument("--tls-ca", help="CA certificate (PEM) for a tls:// scheduler")
        p.add_argument("--tls-cert", help="client certificate (PEM)")
        p.add_argument("--tls-key", help="client private key (PEM)")
        p.add_argument("--resume", action="store_true",
                       help="continue a stopped campaign in --out, skipping finished runs")
        p.add_argument("--force", action="store_true", help="clear a non-empty --out first")
        p.add_argument("--runs", type=int, help="replace the file's runs (a quick look)")
        p.add_argument("--save-runs", action="store_true",
                       help="also write every run's full results.csv under runs/")
        p.add_argument("--no-report", action="store_true", help="skip figures and HTML")
        p.add_argument("--allow-function", action="append", metavar="MODULE:FUNCTION",
                       help="run this function of a function campaign (code the file names; "
                            "the shipped ones need no permission)")
        p.add_argument("--quiet", action="store_true", help="no progress output")
    elif name == "bench":
        p.add_argument("--fmu-dir", default=None,
                       help="folder with the built FMUs, relative to the current folder "
                            "(default: the FMU cache of --fmu-kind)")
        p.add_argument("--fmu-kind", choices=("native", "python"), default=None,
                       help=FMU_KIND_HELP)
        p.add_argument("--what", nargs="*",
                       help="which benchmarks: compare libcosim overhead growth memory "
                            "profile campaign all (default: all but profile and campaign)")
        p.add_argument("--stop", type=float, help="simulated seconds per run (default 100)")
        p.add_argument("--scenarios", help="comma-separated scenario names (default: "
                                           "paper_steering,remus6dof_depth_heading)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="remus-cosim",
        description="REMUS AUV co-simulation: FMUs, scenarios, results.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, _, help_text) in SUBCOMMANDS.items():
        _add_arguments(name, sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "scenario", None):
        # a shipped scenario by name for every command that takes one
        from remus_cosim.runner.run import resolve_scenario

        args.scenario = resolve_scenario(args.scenario)
    args.whole_process = argv is None  # the real command line, not a call from Python
    module_name, func_name, _ = SUBCOMMANDS[args.command]
    if args.command == "validate":
        from remus_cosim.runner.campaign_spec import is_campaign_file

        if is_campaign_file(args.scenario):
            module_name, func_name = _NS + "runner.campaign", "cli_validate_campaign"
    func = getattr(importlib.import_module(module_name), func_name)
    try:
        status = int(func(args) or 0)
    except BrokenPipeError:  # `remus-cosim info X | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:  # Ctrl-C before a command's own handling of it
        print(f"remus-cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    return status


if __name__ == "__main__":
    sys.exit(main())
