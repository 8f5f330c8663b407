"""Build every ridecomfort FMU and check it: ``python build_fmus.py [NAME ...] [--out DIR] [--force]``.

A thin command over the package's builder, :mod:`orchestrator.fmubuild.builder` (the
same as ``python -m orchestrator.fmubuild.builder``); its docstring says what is built
and where it goes. In a source checkout FMUs go to ``build/fmus/``.

``python build_fmus.py --standalone [NAME ...] [--scenario SCENARIO] [--set NAME.PARAMETER=VALUE ...]``
exports standalone C FMUs (no Python at run time) to ``build/fmus/standalone/``
instead: :mod:`orchestrator.cli.export_standalone` (the same as ``python -m orchestrator.cli.export_standalone``),
which uses :mod:`orchestrator.fmubuild.standalone`.
"""

import sys

if __name__ == "__main__":
    if "--standalone" in sys.argv[1:]:
        from orchestrator.cli.export_standalone import main

        sys.exit(main([a for a in sys.argv[1:] if a != "--standalone"]))
    from orchestrator.fmubuild.builder import main

    sys.exit(main())
