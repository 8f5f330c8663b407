"""The FMU sources: one script per FMU in ``<kind>/<name>_fmu.py`` and the shared
FMI glue ``ridecomfort_fmi.py``. Installed as the package ``ridecomfort_fmus``
for the builder (:mod:`orchestrator.fmubuild.builder`) to read; the host never imports
these modules: inside an FMU they run under private names."""
